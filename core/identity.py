"""Which light, and where it comes from: the value types the node builders
(``nodes/``), the sync and the render engine (``addon/``) share.

They hold Blender objects but import no Blender module, so every layer
reads them from here without climbing (the engine imports nothing from the
node builders).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class LightSource:
    """Where a light comes from: its object; for a light reached through an
    instance, which one (``instance``), and either the collection
    instancers placing it (``chain``, outermost first) or its world matrix
    (``matrix``, for instances only evaluation makes).  ``toggles``: its
    hide_render is animated."""

    obj: Any  # a bpy.types.Object
    instance: str = ""
    matrix: tuple | None = None  # row-major 4x4
    chain: tuple = ()
    toggles: bool = False

    def renders_now(self) -> bool:
        return not (self.toggles and self.obj.hide_render)

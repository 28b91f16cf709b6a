"""Which light, and where it comes from: the value types the node builders
(``nodes/``), the sync and the render engine (``addon/``) share.

They hold Blender objects (or their session ids) but import no Blender module,
so every layer reads them from here without climbing (the engine imports
nothing from the node builders).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True, repr=False)
class LightId:
    """Which light: its object's session id (Blender's ``session_uid``,
    never reused while Blender runs) and, for a light reached through
    instances, the instancers' (outermost first) and, for one that only
    evaluation makes, its persistent id in the depsgraph.  Equal
    exactly where those are: names are for people (any name works, two
    instancers called "A / B" and "A" then "B" differ).  ``name`` is the
    light's, ``where`` the instance's ("" for the light itself).  Lights
    sort by their label, which survives save and reload (session ids do not),
    and shows as it (in reports, and in the digests stored in a file)."""

    obj: int
    via: tuple[int, ...] = ()
    persistent_id: tuple[int, ...] = ()
    name: str = field(default="", compare=False)
    where: str = field(default="", compare=False)

    @property
    def label(self) -> str:
        """The light's name, and the instance's where it is one ("Light @ Empty")."""
        return f"{self.name} @ {self.where}" if self.where else self.name

    def __lt__(self, other: LightId) -> bool:
        mine = (self.label, self.obj, self.via, self.persistent_id)
        return mine < (other.label, other.obj, other.via, other.persistent_id)

    def __str__(self) -> str:
        return self.label

    def __repr__(self) -> str:
        return repr(self.label)


#: What a light is known by in the lighting (``LightParams.name``): its
#: ``LightId`` where a Blender scene is read, a plain name where none is
#: (the bpy-free tests, random GL cases).
LightRef = LightId | str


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

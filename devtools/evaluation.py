"""The scene as Blender evaluates it for a final render (tests and tools
only): render modifier levels, render visibility, render resolutions.

A script's depsgraph (``view_layer.depsgraph``,
``bpy.context.evaluated_depsgraph_get()``) is the viewport's: a
Subdivision modifier at its viewport level, an object hidden in viewports
left out, a render-only modifier not applied.  Blender makes a render
depsgraph only for a render, and hands it to the render engine; so
:func:`for_render` renders the view layer with a render engine of its own
that draws nothing and reads the scene from the depsgraph it is given.
"""

from __future__ import annotations

from typing import Callable, TypeVar

import bpy

T = TypeVar("T")

ENGINE = "FF_CHECK_EVALUATION"

_pending: dict = {}


class _Evaluation(bpy.types.RenderEngine):
    """Draws nothing: calls the pending reader with the render depsgraph."""

    bl_idname = ENGINE
    bl_label = "Fixed Function check (evaluation only)"

    def render(self, depsgraph):
        read = _pending.pop("read", None)
        if read is None:
            return
        try:
            _pending["result"] = read(depsgraph)
        except BaseException as error:  # noqa: BLE001 - raised again outside the render
            _pending["error"] = error


def for_render(scene: bpy.types.Scene, layer: bpy.types.ViewLayer, read: Callable[[bpy.types.Depsgraph], T]) -> T:
    """``read(depsgraph)`` with Blender's evaluation of ``layer`` of
    ``scene`` for a final render of its current frame; what it returns.
    (The render's handlers run as for any render; the scene's engine is
    the same before and after.)"""
    if not _Evaluation.is_registered:
        bpy.utils.register_class(_Evaluation)
    engine = scene.render.engine
    _pending.clear()
    _pending["read"] = read
    try:
        scene.render.engine = ENGINE
        with bpy.context.temp_override(scene=scene):
            bpy.ops.render.render(layer=layer.name, scene=scene.name)
    finally:
        scene.render.engine = engine
        _pending.pop("read", None)
    if "error" in _pending:
        raise _pending.pop("error")
    if "result" not in _pending:
        raise RuntimeError(f"the evaluation render of view layer {layer.name!r} did not run")
    return _pending.pop("result")

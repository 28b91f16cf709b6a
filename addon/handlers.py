"""Keep materials in step with edits made outside the add-on's own panels
(a light's colour, type or visibility, a new light, a keyframe) without a
manual sync.

Transform-only updates need no sync: drivers and Vector Transform nodes
carry light and camera transforms.  The exceptions are culling, which
depends on where lights and objects are, and instancers, whose lights are
placed at sync; then a moved object re-syncs (cheaply: an unchanged result
is detected from a digest).  The handler never raises into Blender: the
sync reports its own failures, and anything else is one line on stderr.
"""

import sys

import bpy
from bpy.app.handlers import persistent

from . import scene_state, sync

WATCHED = (bpy.types.Light, bpy.types.Material, bpy.types.Scene, bpy.types.Collection, bpy.types.Action)


def needs_sync(update, culling: bool) -> bool:
    target = update.id
    if isinstance(target, bpy.types.Object):
        if target.type == "CAMERA":
            return False
        transform_only = update.is_updated_transform and not (update.is_updated_geometry or update.is_updated_shading)
        instancer = target.instance_type != "NONE" or any(m.type == "NODES" for m in getattr(target, "modifiers", ()))
        return culling or instancer or not transform_only
    return isinstance(target, WATCHED)


_rendering = False


@persistent
def on_render_start(*_args) -> None:
    """A render (also a blocking one, headless) reads the trees as they are:
    frame changes during it must not sync."""
    global _rendering
    _rendering = True


@persistent
def on_render_end(*_args) -> None:
    global _rendering
    _rendering = False


RENDER_HANDLERS = (("render_init", on_render_start), ("render_complete", on_render_end),
                   ("render_cancel", on_render_end))


@persistent
def on_depsgraph_update(scene, depsgraph):
    try:
        if _rendering or bpy.app.is_job_running("RENDER"):
            return
        culling = scene_state.cull_threshold(scene) > 0.0
        if any(needs_sync(update, culling) for update in depsgraph.updates):
            sync.sync_scene(scene)
    except Exception as error:  # noqa: BLE001 - a handler must not raise into Blender
        print(f"Fixed Function: update handler: {type(error).__name__}: {error}", file=sys.stderr)


def register() -> None:
    bpy.app.handlers.depsgraph_update_post.append(on_depsgraph_update)
    for name, handler in RENDER_HANDLERS:
        getattr(bpy.app.handlers, name).append(handler)


def unregister() -> None:
    for name, handler in (("depsgraph_update_post", on_depsgraph_update),) + RENDER_HANDLERS:
        if handler in getattr(bpy.app.handlers, name):
            getattr(bpy.app.handlers, name).remove(handler)

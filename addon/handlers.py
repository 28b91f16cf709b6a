"""Keep materials in step with edits made outside the add-on's own panels
(a light's colour, type or visibility, a new light) without a manual sync.

Transform-only updates need no sync: drivers and Vector Transform nodes
carry light and camera transforms.  The exception is culling, which depends
on where lights and objects are, so with culling on a moved light or mesh
re-syncs (cheaply: an unchanged result is detected from a digest).
"""

import bpy
from bpy.app.handlers import persistent

from . import sync

WATCHED = (bpy.types.Light, bpy.types.Material, bpy.types.Scene, bpy.types.Collection)


def needs_sync(update, culling: bool) -> bool:
    target = update.id
    if isinstance(target, bpy.types.Object):
        if target.type == "CAMERA":
            return False
        transform_only = update.is_updated_transform and not (update.is_updated_geometry or update.is_updated_shading)
        return culling or not transform_only
    return isinstance(target, WATCHED)


@persistent
def on_depsgraph_update(scene, depsgraph):
    if bpy.app.is_job_running("RENDER"):
        return
    culling = scene.fixed_function.cull_threshold > 0.0
    if any(needs_sync(update, culling) for update in depsgraph.updates):
        sync.sync_scene(scene)


def register() -> None:
    bpy.app.handlers.depsgraph_update_post.append(on_depsgraph_update)


def unregister() -> None:
    if on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(on_depsgraph_update)

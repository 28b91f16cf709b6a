"""Keep materials in step with edits made outside the add-on's own panels
(a light's colour, type or visibility, a new light) without a manual sync."""

import bpy
from bpy.app.handlers import persistent

from . import sync

WATCHED = (bpy.types.Light, bpy.types.Object, bpy.types.Material, bpy.types.Scene, bpy.types.Collection)


@persistent
def on_depsgraph_update(scene, depsgraph):
    if bpy.app.is_job_running("RENDER"):
        return
    if any(isinstance(update.id, WATCHED) for update in depsgraph.updates):
        sync.sync_scene(scene)


def register() -> None:
    bpy.app.handlers.depsgraph_update_post.append(on_depsgraph_update)


def unregister() -> None:
    if on_depsgraph_update in bpy.app.handlers.depsgraph_update_post:
        bpy.app.handlers.depsgraph_update_post.remove(on_depsgraph_update)

"""The Fixed Function render engine: the scene drawn as OpenGL 2.1's
fixed-function pipeline drew it, with Blender's ``gpu`` module, in F12,
``bpy.ops.render.render()`` and the viewport's Rendered shading.

One module per concern: ``scene`` reads what a frame draws from the
depsgraph, ``meshes`` reads and uploads meshes, ``textures`` finds and
uploads images, ``programs`` compiles and keeps one program per draw key
(the GLSL comes from ``core.raster``, which writes the lighting plan),
``camera`` makes the matrices, ``draw`` draws, ``final`` hands a frame to
Blender's render result, ``viewport`` draws the 3D viewport, ``settings``
holds the engine's settings and panels, ``report`` what it says.
"""

from __future__ import annotations

import atexit

import bpy

from . import draw, final, settings, viewport


class FixedFunctionRenderEngine(bpy.types.RenderEngine):
    bl_idname = settings.ENGINE
    bl_label = "Fixed Function"
    bl_use_gpu_context = True
    bl_use_postprocess = True

    def update_render_passes(self, scene=None, renderlayer=None):
        self.register_pass(scene, renderlayer, "Combined", 4, "RGBA", "COLOR")
        if renderlayer.use_pass_z:
            self.register_pass(scene, renderlayer, "Depth", 1, "Z", "VALUE")

    def render(self, depsgraph):
        try:
            final.render(self, depsgraph)
        except Exception as error:  # noqa: BLE001 - one line in Blender's report, never a traceback
            self.report({"ERROR"}, f"Fixed Function: {type(error).__name__}: {error}")

    def view_update(self, context, depsgraph):
        try:
            viewport.view_update(self, context, depsgraph)
        except Exception as error:  # noqa: BLE001
            self.report({"ERROR"}, f"Fixed Function: {type(error).__name__}: {error}")

    def view_draw(self, context, depsgraph):
        try:
            viewport.view_draw(self, context, depsgraph)
        except Exception as error:  # noqa: BLE001
            self.report({"ERROR"}, f"Fixed Function: {type(error).__name__}: {error}")


classes = (*settings.classes, FixedFunctionRenderEngine)


def register() -> None:
    settings.register()
    bpy.app.handlers.load_post.append(final.reset)
    atexit.register(release)  # runs before Blender's own exit, registered earlier


def release() -> None:
    """Let the session's GPU data go (final renders' and the viewport's
    shared program) while Blender's GPU module is there to free it."""
    final.release()
    viewport.release()
    draw.release()


def unregister() -> None:
    atexit.unregister(release)
    if final.reset in bpy.app.handlers.load_post:
        bpy.app.handlers.load_post.remove(final.reset)
    release()
    settings.unregister()

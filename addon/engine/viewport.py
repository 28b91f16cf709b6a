"""The 3D viewport's Rendered shading: ``view_update`` reads what changed,
``view_draw`` draws with the viewport's own matrices.

Each viewport keeps its own :class:`Renderer` (its meshes stay uploaded
while the view moves): ``view_update`` reads the scene with the
depsgraph's updates, so only meshes whose geometry changed are read again;
``view_draw`` only writes the view's matrices and draws.  The image is
drawn into a float texture, then onto the region through Blender's
display transform, as Cycles' viewport does.
"""

from __future__ import annotations

import bpy
import gpu

from .camera import View, viewport_view
from .draw import Prepared, Renderer
from .scene import read_frame, updated_ids


class ViewportState:
    """One viewport's renderer and the frame its last update read."""

    def __init__(self):
        self.renderer = Renderer()
        self.prepared: Prepared | None = None
        self.frame = None
        self.stale = True

    def update(self, depsgraph: bpy.types.Depsgraph) -> None:
        """Read the scene again; the first update reads every mesh, later
        ones only those the depsgraph says changed."""
        if self.frame is None:
            self.frame = read_frame(depsgraph, None, None)
        else:
            geometry, anything = updated_ids(depsgraph)
            self.frame = read_frame(depsgraph, geometry, anything)
        self.stale = True

    def release(self) -> None:
        """Let the GPU data go (call it where a GPU context is active)."""
        self.renderer = Renderer()
        self.prepared, self.frame, self.stale = None, None, True

    def draw(self, view: View, width: int, height: int) -> gpu.types.GPUTexture:
        """Draw the last update's frame seen by ``view`` into the renderer's
        float target; its colour texture."""
        if self.stale or self.prepared is None:
            self.prepared = self.renderer.prepare(self.frame)
            self.stale = False
        return self.renderer.draw_target(self.prepared, view.camera_matrix, view.view, view.projection, width,
                                         height)


def state_of(engine: bpy.types.RenderEngine) -> ViewportState:
    state = getattr(engine, "_ff_viewport", None)
    if state is None:
        state = ViewportState()
        engine._ff_viewport = state
    return state


def view_update(engine: bpy.types.RenderEngine, context: bpy.types.Context, depsgraph: bpy.types.Depsgraph) -> None:
    state_of(engine).update(depsgraph)


def view_draw(engine: bpy.types.RenderEngine, context: bpy.types.Context, depsgraph: bpy.types.Depsgraph) -> None:
    state = state_of(engine)
    if state.frame is None:
        state.update(depsgraph)
    region, region_3d = context.region, context.region_data
    texture = state.draw(viewport_view(region_3d.view_matrix, region_3d.window_matrix), region.width, region.height)
    from gpu_extras.presets import draw_texture_2d
    gpu.state.blend_set("ALPHA_PREMULT")
    engine.bind_display_space_shader(depsgraph.scene)
    draw_texture_2d(texture, (0, 0), region.width, region.height)
    engine.unbind_display_space_shader()
    gpu.state.blend_set("NONE")

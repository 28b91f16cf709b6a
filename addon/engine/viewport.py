"""The 3D viewport's Rendered shading: ``view_update`` reads what changed,
``view_draw`` draws with the viewport's own matrices.

Blender calls ``view_update`` with the viewport's depsgraph (viewport
visibility, viewport modifier levels) whenever it changed, and
``view_draw`` at each redraw with the region's matrices
(``RegionView3D.view_matrix`` and ``window_matrix``: the camera view, a
free perspective or an orthographic view).  Each viewport keeps its own
:class:`ViewportState` (its meshes stay uploaded while the view moves):
``view_update`` reads the scene with the depsgraph's updates, so only
meshes whose geometry changed are read again; ``view_draw`` draws.

A still view converges to the F12 image: each redraw draws one more of the
render's sub-pixel samples (``core.projection.sample_offsets``, F12's
set) and adds it to a float accumulation on the GPU, then asks for the
next redraw until every sample is in; any change (an update, another view,
a resized region, another pixel size) starts again from the first.  The
render's Pixel Size (``scene.render.preview_pixel_size``, Blender's
setting for viewport renders) draws at a fraction of the region's
resolution and shows each pixel as a block of that many screen pixels
(nearest upscaling, the low-resolution look).  The image is shown through
Blender's display transform, as Cycles' viewport does.
"""

from __future__ import annotations

import math

import bpy
import gpu
import numpy as np

from ...core.projection import sample_offsets
from .camera import View, viewport_view
from .draw import Prepared, Renderer
from .final import samples as render_samples
from .scene import read_frame, updated_ids

#: The shader that adds a sample into the accumulation and shows the
#: accumulation: texel ``floor(uv * size)`` times ``scale`` (no filtering,
#: so an upscaled pixel is a block of equal screen pixels).
_IMAGE_VERTEX = "void main() { uv = pos; gl_Position = vec4(mix(rect.xy, rect.zw, pos), 0.0, 1.0); }"
_IMAGE_FRAGMENT = """
void main() {
  ivec2 size = textureSize(image, 0);
  ivec2 texel = min(ivec2(uv * vec2(size)), size - 1);
  colour = texelFetch(image, texel, 0) * scale;
}
"""
_image_program: list = []


def pixel_size(scene: bpy.types.Scene) -> int:
    """Screen pixels per drawn pixel: the render's Pixel Size (Automatic:
    2 on a high-density display, else 1, as Blender decides it)."""
    value = scene.render.preview_pixel_size
    if value == "AUTO":
        return 2 if bpy.context.preferences.system.pixel_size > 1.5 else 1
    return int(value)


def low_resolution(width: int, height: int, pixels: int) -> tuple[int, int]:
    """The drawn image's size for a region of ``width`` x ``height`` at
    ``pixels`` screen pixels a pixel: enough blocks to cover the region."""
    return max(1, math.ceil(width / pixels)), max(1, math.ceil(height / pixels))


def covering(projection: np.ndarray, width: int, height: int, covered_width: int, covered_height: int) -> np.ndarray:
    """``projection`` (the region's, ``width`` x ``height`` pixels) made to
    span ``covered_width`` x ``covered_height`` pixels from the same
    bottom-left corner (the blocks of a low resolution overhang the
    region's top and right)."""
    result = np.array(projection, float)
    for row, (size, covered) in enumerate(((width, covered_width), (height, covered_height))):
        scale = size / covered
        result[row] = scale * projection[row] + (scale - 1.0) * projection[3]
    return result


class ViewportState:
    """One viewport's renderer, the frame its last update read, and the
    samples accumulated for the view last drawn."""

    def __init__(self):
        self.renderer = Renderer()
        self.prepared: Prepared | None = None
        self.frame = None
        self.stale = True
        self.pending: tuple[set, set] | None = None  # changes since the last draw: (geometry, any), None: everything
        self.accumulated = 0  # samples added for ``self.drawn``
        self.drawn: tuple | None = None  # what the accumulation shows: view, sizes, samples
        self._accumulation: tuple | None = None  # (width, height, framebuffer, texture)

    def update(self, depsgraph: bpy.types.Depsgraph, space: bpy.types.SpaceView3D | None = None) -> None:
        """Read the scene again; the first update reads every mesh, later
        ones only those the depsgraph says changed since the last draw
        (Blender may update several times before it redraws: a change
        one update reported must not be forgotten by the next); in
        ``space``'s local view only what it holds.  The accumulation starts
        again."""
        if self.frame is None or self.pending is None and self.stale:
            self.pending = None  # every mesh
        else:
            geometry, anything = updated_ids(depsgraph)
            if self.stale and self.pending is not None:
                geometry, anything = geometry | self.pending[0], anything | self.pending[1]
            self.pending = (geometry, anything)
        geometry_changed, changed = self.pending if self.pending is not None else (None, None)
        self.frame = read_frame(depsgraph, geometry_changed, changed, shown=local_view(space))
        self.stale = True
        self.accumulated = 0

    def release(self) -> None:
        """Let the GPU data go (call it where a GPU context is active)."""
        self.renderer = Renderer()
        self.prepared, self.frame, self.stale, self.pending = None, None, True, None
        self.accumulated, self.drawn, self._accumulation = 0, None, None

    def draw(self, view: View, width: int, height: int, samples: int = 1, pixels: int = 1
             ) -> tuple[gpu.types.GPUTexture, int]:
        """Add the next sample of the last update's frame seen by ``view``
        (a ``width`` x ``height`` region at ``pixels`` screen pixels a
        pixel) to the accumulation, unless all ``samples`` are in; the
        accumulation's texture (the sum, low resolution) and how many
        samples it holds."""
        low_width, low_height = low_resolution(width, height, pixels)
        drawn = (view.view.tobytes(), view.projection.tobytes(), width, height, pixels, samples)
        if drawn != self.drawn:
            self.drawn, self.accumulated = drawn, 0
        if self.stale or self.prepared is None:
            self.prepared = self.renderer.prepare(self.frame)
            self.stale, self.pending = False, (set(), set())
        framebuffer, texture = self._target(low_width, low_height)
        if self.accumulated < samples:
            projection = covering(view.projection, width, height, low_width * pixels, low_height * pixels)
            offset = sample_offsets(samples)[self.accumulated]
            sample = self.renderer.draw_target(self.prepared, view.camera_matrix, view.view, projection, low_width,
                                               low_height, offset, numbers=self.accumulated == 0, with_depth=False)
            with framebuffer.bind():
                if self.accumulated == 0:
                    framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0))
                gpu.state.blend_set("ADDITIVE_PREMULT")
                draw_image(sample, (-1.0, -1.0, 1.0, 1.0), 1.0)
                gpu.state.blend_set("NONE")
            self.accumulated += 1
        return texture, self.accumulated

    def _target(self, width: int, height: int):
        if self._accumulation is None or self._accumulation[:2] != (width, height):
            texture = gpu.types.GPUTexture((width, height), format="RGBA32F")
            self._accumulation = (width, height, gpu.types.GPUFrameBuffer(color_slots=(texture,)), texture)
        return self._accumulation[2], self._accumulation[3]


def draw_image(texture: gpu.types.GPUTexture, rect: tuple, scale: float) -> None:
    """Draw ``texture`` times ``scale`` over ``rect`` (x0, y0, x1, y1 in
    clip space), each screen pixel showing the texel it lies in."""
    from gpu_extras.batch import batch_for_shader
    if not _image_program:
        info = gpu.types.GPUShaderCreateInfo()
        info.vertex_in(0, "VEC2", "pos")
        interface = gpu.types.GPUStageInterfaceInfo("ff_viewport_image")
        interface.smooth("VEC2", "uv")
        info.vertex_out(interface)
        info.push_constant("VEC4", "rect")
        info.push_constant("FLOAT", "scale")
        info.sampler(0, "FLOAT_2D", "image")
        info.fragment_out(0, "VEC4", "colour")
        info.vertex_source(_IMAGE_VERTEX)
        info.fragment_source(_IMAGE_FRAGMENT)
        shader = gpu.shader.create_from_info(info)
        corners = ((0.0, 0.0), (1.0, 0.0), (0.0, 1.0), (1.0, 1.0))
        _image_program.append((shader, batch_for_shader(shader, "TRI_STRIP", {"pos": corners})))
    shader, batch = _image_program[0]
    shader.bind()
    shader.uniform_float("rect", rect)
    shader.uniform_float("scale", scale)
    shader.uniform_sampler("image", texture)
    batch.draw(shader)


def release() -> None:
    """Let the shared image program go (with the session's GPU data)."""
    _image_program.clear()


def local_view(space: bpy.types.SpaceView3D | None):
    """Which instances ``space`` shows when it is in local view (None:
    every one): the instancer's membership decides for its instances, as
    Cycles decides it."""
    if space is None or getattr(space, "local_view", None) is None:
        return None
    return lambda inst: (inst.parent if inst.is_instance and inst.parent is not None
                         else inst.object).visible_in_viewport_get(space)


def _space(context) -> bpy.types.SpaceView3D | None:
    space = getattr(context, "space_data", None)
    return space if getattr(space, "type", None) == "VIEW_3D" else None


def state_of(engine: bpy.types.RenderEngine) -> ViewportState:
    state = getattr(engine, "_ff_viewport", None)
    if state is None:
        state = ViewportState()
        engine._ff_viewport = state
    return state


def view_update(engine: bpy.types.RenderEngine, context: bpy.types.Context, depsgraph: bpy.types.Depsgraph) -> None:
    state_of(engine).update(depsgraph, _space(context))


def view_draw(engine: bpy.types.RenderEngine, context: bpy.types.Context, depsgraph: bpy.types.Depsgraph) -> None:
    """Draw the next sample and show the samples so far over the region;
    ask for another redraw until the render's sample count is in."""
    state = state_of(engine)
    if state.frame is None:
        state.update(depsgraph, _space(context))
    scene = depsgraph.scene
    region, region_3d = context.region, context.region_data
    width, height, pixels, samples = region.width, region.height, pixel_size(scene), render_samples(scene)
    view = viewport_view(region_3d.view_matrix, region_3d.window_matrix)
    texture, accumulated = state.draw(view, width, height, samples, pixels)
    low_width, low_height = low_resolution(width, height, pixels)
    rect = (-1.0, -1.0, 2.0 * low_width * pixels / width - 1.0, 2.0 * low_height * pixels / height - 1.0)
    gpu.state.blend_set("ALPHA_PREMULT")
    engine.bind_display_space_shader(scene)
    draw_image(texture, rect, 1.0 / accumulated)
    engine.unbind_display_space_shader()
    gpu.state.blend_set("NONE")
    if accumulated < samples:
        engine.tag_redraw()

"""The engine's viewport (Rendered shading) as Blender drives it: the view
layer's own depsgraph (viewport visibility and modifier levels), its
updates handed to ``view_update`` in the depsgraph update as Blender's
``ED_render_scene_update`` does, and ``view_draw`` at each redraw with
region data whose matrices are Blender's own (an object's world matrix
inverted, ``Object.calc_matrix_camera``), drawn into a region-sized float
framebuffer with the region's pixel-space matrices.  Headless, the GPU
draws only inside a render engine: every redraw runs inside a render of
the engine itself (its ``render`` replaced for that call)."""

from __future__ import annotations

import types

import bpy
import numpy as np
import pytest

from devtools import engine_check, harness, scenes
from devtools.compare import BOUNDS

BOUND = BOUNDS["VIEWPORT"]  # the viewport against F12: both drawn by the same programs; float32 sums


def _modules():
    from bl_ext.user_default.fixed_function.addon.engine import final, viewport
    return final, viewport


class Viewport:
    """One 3D viewport showing ``scene`` in Rendered shading: a region of
    ``size`` pixels looking through ``view`` (an object: its inverted world
    matrix is the view matrix, ``calc_matrix_camera`` the window matrix)."""

    def __init__(self, scene, view, size):
        final, viewport = _modules()
        self.scene, self.view, self.size = scene, view, size
        self.state = viewport.ViewportState()
        self.redraws_asked = 0
        self.space = None  # the SpaceView3D, where a test needs a real one (local view)
        self._opened = False
        bpy.app.handlers.depsgraph_update_post.append(self._on_update)

    def _on_update(self, _scene, depsgraph):
        """Blender hands a viewport's engine each update of the viewport's
        depsgraph while the update's tags are still set."""
        if self._opened:
            _final, viewport = _modules()
            viewport.view_update(self._engine(None), types.SimpleNamespace(space_data=self.space), depsgraph)

    def _engine(self, engine):
        """The engine the viewport draws with: the real one (inside a
        render) with this viewport's state, ``tag_redraw`` counted."""
        viewport = self

        class Engine:
            _ff_viewport = self.state

            def tag_redraw(self):
                viewport.redraws_asked += 1

            def __getattr__(self, name):
                return getattr(engine, name)

        return Engine()

    def region_data(self, depsgraph):
        width, height = self.size
        window = self.view.calc_matrix_camera(depsgraph, x=width, y=height)
        view_matrix = self.view.matrix_world.inverted()
        return types.SimpleNamespace(
            space_data=self.space, region=types.SimpleNamespace(width=width, height=height),
            region_data=types.SimpleNamespace(view_matrix=view_matrix, window_matrix=window,
                                              perspective_matrix=window @ view_matrix))

    def redraw(self) -> np.ndarray:
        """One redraw of the region, as shown (H, W, 4, row 0 at the top)."""
        return _in_engine(self.scene, self._redraw)

    def _redraw(self, engine, _render_depsgraph):
        import gpu
        from mathutils import Matrix
        _final, viewport = _modules()
        depsgraph = bpy.context.evaluated_depsgraph_get()  # the view layer's: the viewport's
        assert depsgraph.mode == "VIEWPORT"
        context = self.region_data(depsgraph)
        wrapped = self._engine(engine)
        if not self._opened:  # Blender's first draw of a Rendered viewport updates first
            viewport.view_update(wrapped, context, depsgraph)
            self._opened = True
        width, height = self.size
        region = gpu.types.GPUOffScreen(width, height, format="RGBA32F")
        with region.bind(), gpu.matrix.push_pop(), gpu.matrix.push_pop_projection():
            framebuffer = gpu.state.active_framebuffer_get()
            framebuffer.clear(color=(0.0, 0.0, 0.0, 0.0))
            gpu.matrix.load_identity()  # ED_region_pixelspace: one unit a pixel
            gpu.matrix.load_projection_matrix(Matrix(((2 / width, 0, 0, -1), (0, 2 / height, 0, -1),
                                                      (0, 0, -1, 0), (0, 0, 0, 1))))
            viewport.view_draw(wrapped, context, depsgraph)
            pixels = gpu.types.Buffer("FLOAT", width * height * 4)
            framebuffer.read_color(0, 0, width, height, 4, 0, "FLOAT", data=pixels)
        region.free()
        return np.frombuffer(memoryview(pixels), np.float32).reshape(height, width, 4)[::-1].copy()

    def converge(self, limit: int = 64) -> tuple[np.ndarray, int]:
        """Redraw while the engine asks for another redraw: the last image
        and how many redraws it took."""
        for count in range(1, limit + 1):
            asked = self.redraws_asked
            image = self.redraw()
            if self.redraws_asked == asked:
                return image, count
        raise AssertionError(f"still asking for redraws after {limit}")

    def close(self) -> None:
        bpy.app.handlers.depsgraph_update_post.remove(self._on_update)
        _in_engine(self.scene, lambda _engine, _depsgraph: self.state.release())  # freed where it lives


def _in_engine(scene, job):
    """``job(engine, depsgraph)`` inside a render of the engine itself (its
    GPU context); what it returns."""
    final, _viewport = _modules()
    if scene.render.engine != engine_check.ENGINE:  # (setting it, even unchanged, is an edit)
        scene.render.engine = engine_check.ENGINE
    results = []
    original = final.render

    def render(engine, depsgraph):
        try:
            results.append(job(engine, depsgraph))
        except BaseException as error:  # noqa: BLE001 - the engine would report it as one line: raise it in the test
            results.append(error)

    final.render = render
    try:
        bpy.ops.render.render(scene=scene.name)
    finally:
        final.render = original
    (result,) = results
    if isinstance(result, BaseException):
        raise result
    return result


@pytest.fixture
def views(ff):
    opened = []

    def open_viewport(scene, view, size):
        opened.append(Viewport(scene, view, size))
        return opened[-1]

    yield open_viewport
    for viewport in opened:
        viewport.close()


def _f12(scene, tmp_path, name="f12"):
    image, _passes, _seconds = engine_check.render(scene, tmp_path / f"{name}.exr")
    return image


def _scene(size=(80, 60), samples=1):
    """A lit sphere over a flat-shaded floor, a camera-space light (it
    follows the view), a point light; the startup file's machinery
    (Blender's default view layer) with nothing else."""
    scene = harness.new_scene()
    camera = scenes.add_camera(scene, location=(0.5, -6.0, 1.5), target=(0.0, 0.0, 0.0))
    material = scenes.ff_material("View", diffuse=(0.3, 0.6, 0.8), specular=(0.5, 0.5, 0.5), shininess=20.0)
    sphere = scenes.add_sphere(scene, material, segments=24, rings=12)
    floor = scenes.add_plane(scene, scenes.ff_material("Floor", shade_model="FLAT", diffuse=(0.8, 0.7, 0.2)),
                             location=(0.0, 0.0, -1.0), size=5.0, subdivisions=3, name="Floor")
    scenes.add_light(scene, "POINT", (2.0, -3.0, 2.0), quadratic_attenuation=0.05)
    scenes.add_light(scene, "POINT", (0.0, 0.0, 0.0), name="Head", space="CAMERA", diffuse=(0.3, 0.3, 0.3))
    harness.configure_exact_render(scene, *size)
    scene.fixed_function_render.samples = samples
    return scene, camera, sphere, floor


def test_a_still_viewport_converges_to_the_f12_image_one_sample_a_redraw(views, tmp_path):
    """With 4 samples, each redraw adds one and asks for the next redraw
    until the 4 are in; then the region shows the F12 image and asks for
    nothing more.  An edit starts again from one sample."""
    scene, camera, sphere, _floor = _scene(samples=4)
    f12 = _f12(scene, tmp_path)
    view = views(scene, camera, (80, 60))
    first = view.redraw()
    assert view.redraws_asked == 1
    edges = np.abs(first - f12).max()
    assert edges > 0.05  # one sample is the aliased image
    image, count = view.converge()
    assert count == 3 and view.redraws_asked == 3
    covered = f12[..., 3] > 0.0
    assert covered.sum() > 1000
    assert np.abs(image - f12).max() <= BOUND
    assert np.abs(view.redraw() - f12).max() <= BOUND and view.redraws_asked == 3  # still: nothing more asked

    sphere.active_material.fixed_function.diffuse = (0.9, 0.2, 0.1)
    bpy.context.view_layer.update()  # the edit's depsgraph update: view_update
    view.redraw()
    assert view.redraws_asked == 4 and view.state.accumulated == 1
    image, count = view.converge()
    assert count == 3
    assert np.abs(image - _f12(scene, tmp_path, "edited")).max() <= BOUND


def test_viewport_draws_the_viewports_depsgraph_modifier_levels_and_visibility(views, tmp_path):
    """The viewport shows what the viewport evaluates: a Subdivision
    modifier at its viewport level (1, render 2), a Decimate modifier shown
    in the viewport only, an object hidden in viewports but rendered left out,
    and one hidden from render but shown in viewports drawn; F12 of the
    same choices made for render is the reference."""
    scene, camera, sphere, floor = _scene()
    cube = scenes.add_sphere(scene, scenes.ff_material("Cube", shade_model="SMOOTH", diffuse=(0.2, 0.8, 0.3),
                                                       specular=(0.6, 0.6, 0.6), shininess=30.0),
                             location=(1.4, -0.5, 0.0), radius=0.5, segments=6, rings=4, name="Coarse")
    subdivision = cube.modifiers.new("Subdivision", "SUBSURF")
    subdivision.levels, subdivision.render_levels = 1, 2
    decimate = floor.modifiers.new("Decimate", "DECIMATE")  # shown in the viewport only
    decimate.ratio, decimate.show_render = 0.3, False
    sphere.hide_viewport = True  # hidden in viewports (the monitor icon), rendered
    ghost = scenes.add_sphere(scene, scenes.ff_material("Ghost", diffuse=(1.0, 0.0, 1.0)),
                              location=(-1.5, -0.5, 0.3), radius=0.4, segments=12, rings=6, name="Ghost")
    ghost.hide_render = True
    view = views(scene, camera, (80, 60))
    shown = view.redraw()
    f12 = _f12(scene, tmp_path, "render_choices")
    assert np.abs(shown - f12).max() > 0.1  # what F12 renders is not what the viewport shows
    subdivision.render_levels, decimate.show_render = 1, True
    sphere.hide_render, ghost.hide_render = True, False
    expected = _f12(scene, tmp_path, "viewport_choices")
    assert (expected[..., 3] > 0).sum() > 1000
    assert np.abs(shown - expected).max() <= BOUND


def test_any_view_perspective_or_orthographic_and_resized_without_reading_meshes(views, tmp_path):
    """The region's matrices decide the view, not the scene's camera: a
    free perspective view from elsewhere and an orthographic one, in
    regions of other sizes, each the F12 image through a camera placed as
    that view; navigating and resizing read no mesh again."""
    scene, camera, _sphere, _floor = _scene()
    free = scenes.add_camera(scene, location=(-3.0, -4.0, 2.5), target=(0.0, 0.0, -0.3), lens=35, name="Free")
    ortho = scenes.add_camera(scene, location=(4.0, -2.0, 3.0), target=(0.0, 0.0, -0.5), name="Ortho")
    ortho.data.type, ortho.data.ortho_scale = "ORTHO", 5.0
    view = views(scene, free, (96, 54))
    views_shown = [(free, (96, 54), view.redraw())]
    reads = view.state.renderer.meshes.reads
    view.view, view.size = ortho, (64, 64)
    views_shown.append((ortho, (64, 64), view.redraw()))
    view.size = (50, 70)  # the region resized
    views_shown.append((ortho, (50, 70), view.redraw()))
    assert view.state.renderer.meshes.reads == reads == 2
    for seen, (width, height), image in views_shown:
        scene.camera = seen
        scene.render.resolution_x, scene.render.resolution_y = width, height
        expected = _f12(scene, tmp_path, f"{seen.name}_{width}")
        assert (expected[..., 3] > 0).sum() > 500
        assert np.abs(image - expected).max() <= BOUND, (seen.name, width, height)


def test_edits_of_numbers_topology_and_materials_redraw_as_f12(views, tmp_path):
    """Each edit reaches the viewport through its depsgraph update: a
    light's colour and a material's (no mesh read), a mesh's topology (that
    mesh alone read again), another material in a slot; after each the
    region is the F12 image of the edited scene."""
    import bmesh
    scene, camera, sphere, floor = _scene()
    view = views(scene, camera, (80, 60))
    view.redraw()
    meshes = view.state.renderer.meshes
    assert meshes.reads == 2

    def edited(name):
        bpy.context.view_layer.update()
        shown = view.redraw()
        assert np.abs(shown - _f12(scene, tmp_path, name)).max() <= BOUND, name

    bpy.data.objects["Point Light"].data.color = (1.0, 0.3, 0.2)
    sphere.active_material.fixed_function.shininess = 60.0
    edited("numbers")
    assert meshes.reads == 2
    bm = bmesh.new()
    bm.from_mesh(floor.data)
    bmesh.ops.subdivide_edges(bm, edges=bm.edges[:], cuts=1, use_grid_fill=True)
    bm.to_mesh(floor.data)
    bm.free()
    floor.data.vertices[5].co.z += 0.4
    floor.data.update()
    edited("topology")
    assert meshes.reads == 3
    floor.material_slots[0].material = scenes.ff_material("Other", diffuse=(0.1, 0.3, 0.9), shade_model="SMOOTH")
    edited("material")


def test_a_mesh_in_edit_mode_draws_as_in_object_mode(views, tmp_path):
    """In Edit Mode the viewport's depsgraph holds Blender's wrapper of the
    edit mesh, with no vertices of its own: the region still shows the
    mesh, as F12 in Object Mode draws it, and an edit of the edit mesh
    itself redraws."""
    import bmesh
    scene, camera, sphere, _floor = _scene()
    f12 = _f12(scene, tmp_path)
    view = views(scene, camera, (80, 60))
    bpy.context.view_layer.objects.active = sphere
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        assert sphere.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.is_editmode
        assert np.abs(view.redraw() - f12).max() <= BOUND
        edit = bmesh.from_edit_mesh(sphere.data)
        bmesh.ops.translate(edit, vec=(0.0, 0.0, 0.5), verts=edit.verts[:])
        bmesh.update_edit_mesh(sphere.data)
        bpy.context.view_layer.update()
        moved = view.redraw()
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert np.abs(moved - f12).max() > 0.1
    assert np.abs(moved - _f12(scene, tmp_path, "moved")).max() <= BOUND


def test_pixel_size_draws_low_resolution_blocks_of_the_f12_image(views, tmp_path):
    """Blender's Pixel Size (Render > Performance > Viewport) at 4 in an
    80 x 60 region: the image drawn at 20 x 15, each pixel a 4 x 4 block
    of screen pixels, the F12 image at 20 x 15; a region of 82 x 61 is
    covered by whole blocks from its bottom-left corner."""
    scene, camera, _sphere, _floor = _scene(size=(20, 15))
    small = _f12(scene, tmp_path, "small")
    scene.render.preview_pixel_size = "4"
    view = views(scene, camera, (80, 60))
    shown = view.redraw()
    assert np.abs(shown - np.repeat(np.repeat(small, 4, axis=0), 4, axis=1)).max() <= BOUND
    view.size = (82, 61)
    shown = view.redraw()[::-1]  # row 0 at the bottom: the blocks start there
    padded = np.zeros((64, 84, 4), np.float32)
    padded[:61, :82] = shown
    blocks = padded.reshape(16, 4, 21, 4, 4)
    inside = np.zeros((16, 4, 21, 4), bool)
    inside.reshape(64, 84)[:61, :82] = True
    assert np.all((blocks == blocks[:, :1, :, :1]) | ~inside[..., None])  # every block one colour



def _local_view(objects):
    """Numpad / in the file's 3D viewport with ``objects`` selected: its
    SpaceView3D, now in local view (or out of it again)."""
    window = bpy.context.window_manager.windows[0]
    area = next(a for a in window.screen.areas if a.type == "VIEW_3D")
    region = next(r for r in area.regions if r.type == "WINDOW")
    for obj in bpy.context.view_layer.objects:
        obj.select_set(obj in objects)
    with bpy.context.temp_override(window=window, screen=window.screen, area=area, region=region):
        assert bpy.ops.view3d.localview() == {"FINISHED"}
    return area.spaces.active


def test_local_view_shows_and_lights_with_what_it_holds(views, tmp_path):
    """In local view (numpad /) the viewport draws only the objects it
    holds, lit only by its lights (as Cycles' viewport); out of it again,
    everything: each as F12 with the others hidden from render."""
    scene, camera, sphere, floor = _scene()
    point = bpy.data.objects["Point Light"]
    view = views(scene, camera, (80, 60))
    view.space = _local_view([sphere, point])
    assert view.space.local_view is not None
    local = view.redraw()
    view.space = _local_view([])  # out again
    assert view.space.local_view is None
    bpy.context.view_layer.update()
    everything = view.redraw()
    assert np.abs(everything - _f12(scene, tmp_path, "everything")).max() <= BOUND
    floor.hide_render = bpy.data.objects["Head"].hide_render = True
    expected = _f12(scene, tmp_path, "local")
    assert (expected[..., 3] > 0).sum() > 500 and np.abs(expected - everything).max() > 0.1
    assert np.abs(local - expected).max() <= BOUND

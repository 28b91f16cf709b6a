"""The render engine under the render settings an artist sets: Render
Region (cropped or not), the resolution percentage, the Depth pass on
every background, stereo views, pixel aspect, and the sample count, each
against Blender's own result and Cycles' image of the same frame."""

from __future__ import annotations

import json
import math

import bpy
import numpy as np
import pytest

from bl_ext.user_default.fixed_function.addon import compat
from core import projection
from devtools import compare, engine_check, harness

PIXEL_BOUND = compare.BOUNDS["FIXED_FUNCTION"]


def _report():
    from bl_ext.user_default.fixed_function.addon.engine import report
    return report.last_report


def _startup(size=(40, 30)):
    """Blender's startup scene (opaque film, the grey world) at ``size``,
    with plain linear float output and GL colours' display settings."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    compat.set_image_format(scene.render.image_settings, "OPEN_EXR_MULTILAYER")
    scene.render.image_settings.color_depth = "32"
    scene.view_settings.view_transform = "Standard"
    scene.render.dither_intensity = 0.0
    scene.cycles.samples = 1
    scene.cycles.pixel_filter_type = "BOX"
    scene.cycles.filter_width = 0.01
    scene.cycles.max_bounces = 0
    scene.cycles.use_denoising = False
    scene.cycles.use_adaptive_sampling = False
    for layer in scene.view_layers:
        layer.use_pass_z = True
    return scene


def _render(scene, path, engine=engine_check.ENGINE):
    scene.render.engine = engine
    passes, _seconds = harness.render_passes(scene, path)
    return harness.combined(passes), engine_check.depth_pass(passes)


class _ResultSize(bpy.types.RenderEngine):
    """Asks Blender for a result larger than any frame: Blender gives its
    own result's size (the region's, for a Render Region)."""

    bl_idname = "FF_RESULT_SIZE_PROBE"
    bl_label = "Result size probe"
    sizes: list = []

    def render(self, depsgraph):
        from bl_ext.user_default.fixed_function.addon.engine import camera
        scene = depsgraph.scene
        result = self.begin_result(0, 0, 1 << 20, 1 << 20)
        full = camera.render_size(scene)
        _ResultSize.sizes.append(((result.resolution_x, result.resolution_y),
                                  camera.render_region(scene, *full)[2:]))
        self.end_result(result)


def test_the_frame_size_is_blenders_at_every_percentage(ff):
    """Every percentage 1..100 of a few resolutions, and Render Regions of
    awkward fractions: the engine's size is the one Blender gives its result
    (29 % of 100 is 29 pixels; int(100 * 0.29) was 28, the top row and the
    right column left empty)."""
    scene = harness.new_scene()
    camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
    scene.collection.objects.link(camera)
    scene.camera = camera
    bpy.utils.register_class(_ResultSize)
    try:
        scene.render.engine = _ResultSize.bl_idname
        _ResultSize.sizes, too_small = [], 0
        for resolution in ((100, 100), (37, 23), (1920, 1080)):
            scene.render.resolution_x, scene.render.resolution_y = resolution
            for percentage in range(1, 101):
                scene.render.resolution_percentage = percentage
                try:
                    bpy.ops.render.render(scene=scene.name)
                except RuntimeError as error:  # under one pixel: Blender renders nothing
                    assert "Image too small" in str(error) and min(resolution) * percentage < 100, percentage
                    too_small += 1
        scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 97, 61, 57
        scene.render.use_border = True
        rng = np.random.default_rng(3)
        for crop in (False, True):
            scene.render.use_crop_to_border = crop
            for low_x, high_x, low_y, high_y in [(0.2, 0.7, 0.1, 0.6), (0.3, 0.9, 0.7, 1.0)] + \
                    [tuple(rng.uniform((0.0, 0.55, 0.0, 0.55), (0.45, 1.0, 0.45, 1.0))) for _ in range(40)]:
                render = scene.render
                render.border_min_x, render.border_max_x = low_x, high_x
                render.border_min_y, render.border_max_y = low_y, high_y
                bpy.ops.render.render(scene=scene.name)
    finally:
        bpy.utils.unregister_class(_ResultSize)
    assert len(_ResultSize.sizes) == 300 - too_small + 84 and too_small == 4  # 37 x 23 under 5 %
    wrong = [(blender, ours) for blender, ours in _ResultSize.sizes if blender != tuple(ours)]
    assert not wrong, wrong[:5]


@pytest.mark.parametrize("percentage", [29, 57, 58])
def test_a_percentage_fills_the_whole_result(ff, tmp_path, percentage):
    scene = _startup((100, 100))
    scene.render.resolution_percentage = percentage
    image, _depth = _render(scene, tmp_path / "scaled.exr")
    assert image.shape == (percentage, percentage, 4)
    assert np.all(image[..., 3] == 1.0)  # the opaque film everywhere: the top row and right column too


REGIONS = {"a middle region": (0.2, 0.7, 0.1, 0.6), "a corner, awkward fractions": (0.31, 0.93, 0.67, 1.0)}


@pytest.mark.parametrize("samples", [1, 4])
@pytest.mark.parametrize("region", sorted(REGIONS))
def test_render_region_is_the_whole_frames_region_cropped_or_not(ff, tmp_path, region, samples):
    """Render Region, with and without Crop: the region's pixels are the
    whole frame's (colour and depth, each sample's offset too), placed as
    Cycles places them (the uncropped frame transparent outside the
    region), and the frame is as large as Cycles' (the cropped one: the
    region's size).  It failed with an UnboundLocalError, the whole frame
    written into the region's result."""
    scene = _startup((40, 30))
    scene.render.resolution_percentage = 90
    scene.fixed_function_render.samples = samples
    whole, whole_depth = _render(scene, tmp_path / "whole.exr")
    render = scene.render
    render.use_border = True
    render.border_min_x, render.border_max_x, render.border_min_y, render.border_max_y = REGIONS[region]
    for crop in (False, True):
        render.use_crop_to_border = crop
        image, depth = _render(scene, tmp_path / f"region_{crop}.exr")
        cycles, _cycles_depth = _render(scene, tmp_path / f"cycles_{crop}.exr", "CYCLES")
        assert image.shape == cycles.shape
        inside = cycles[..., 3] > 0.0  # the film is opaque: Cycles' region, where it placed it
        assert np.array_equal(image[..., 3] > 0.0, inside)
        rows, columns = np.nonzero(inside)
        assert inside.sum() == (np.ptp(rows) + 1) * (np.ptp(columns) + 1) > 20  # one rectangle
        if crop:
            assert inside.all()
            rows, columns = np.nonzero(cycles_whole_region(scene, tmp_path))
        window = np.s_[rows.min():rows.max() + 1, columns.min():columns.max() + 1]
        drawn = np.s_[:, :] if crop else window
        assert np.abs(image[drawn] - whole[window]).max() <= 1e-6
        assert np.array_equal(depth[drawn] == 1e10, whole_depth[window] == 1e10)
        assert np.abs(depth[drawn] - whole_depth[window]).max() <= 1e-6 * 20.0
        assert np.all(image[~inside] == 0.0)
        assert not _report().problems


CAMERAS = {
    "perspective": dict(type="PERSP", lens=35.0),
    "shifted, vertical fit": dict(type="PERSP", lens=50.0, shift_x=0.2, shift_y=-0.15, sensor_fit="VERTICAL"),
    "orthographic": dict(type="ORTHO", ortho_scale=7.0, shift_x=-0.1),
    "horizontal fit, tall image": dict(type="PERSP", lens=28.0, sensor_fit="HORIZONTAL"),
}


@pytest.mark.parametrize("camera", sorted(CAMERAS))
def test_projection_is_blenders_own(scene, camera):
    """The projection made from the view frame (the oracle's rays) is
    Blender's camera matrix for the render, clipping included."""
    data = bpy.data.cameras.new("Cam")
    for name, value in CAMERAS[camera].items():
        setattr(data, name, value)
    data.clip_start, data.clip_end = 0.3, 70.0
    obj = bpy.data.objects.new("Cam", data)
    scene.collection.objects.link(obj)
    scene.camera = obj
    scene.render.resolution_x, scene.render.resolution_y = (90, 160) if "tall" in camera else (160, 90)
    scene.render.pixel_aspect_x = 1.0
    frame = [tuple(c) for c in data.view_frame(scene=scene)]
    ours = projection.projection(frame, data.type == "ORTHO", data.clip_start, data.clip_end)
    blender = np.array(obj.calc_matrix_camera(bpy.context.evaluated_depsgraph_get(), x=scene.render.resolution_x,
                                              y=scene.render.resolution_y))
    assert np.allclose(ours, blender, atol=1e-6), (ours, blender)


def cycles_whole_region(scene, tmp_path):
    """Where Cycles puts the region in the whole (uncropped) frame."""
    scene.render.use_crop_to_border = False
    cycles, _depth = _render(scene, tmp_path / "cycles_uncropped.exr", "CYCLES")
    scene.render.use_crop_to_border = True
    return cycles[..., 3] > 0.0


@pytest.mark.parametrize("transparent", [False, True])
def test_depth_on_the_background_is_cycles_no_depth(ff, tmp_path, transparent):
    """The Depth pass where a pixel sees the world: 1e10, as Cycles writes
    and as documented, whether the film is opaque (Blender's default: it
    held the world colour's red) or transparent; on the cube, Cycles'
    depth."""
    scene = _startup((40, 30))
    scene.render.film_transparent = transparent
    image, depth = _render(scene, tmp_path / "engine.exr")
    _cycles, cycles_depth = _render(scene, tmp_path / "cycles.exr", "CYCLES")
    background = compare.interior_mask(cycles_depth >= 1e10)  # the silhouette apart
    cube = compare.interior_mask(cycles_depth < 1e10)
    assert background.sum() > 100 and cube.sum() > 100
    assert np.all(depth[background] == 1e10)
    assert np.all(image[background, 3] == (0.0 if transparent else 1.0))
    assert np.abs(depth[cube] - cycles_depth[cube]).max() <= 1e-4 * cycles_depth[cube].max()


@pytest.mark.parametrize("convergence", ["OFFAXIS", "TOE", "PARALLEL"])
def test_stereo_renders_each_eye_as_cycles(ff, tmp_path, convergence):
    """Output > Stereoscopy, Stereo 3D: each eye drawn through its own
    camera (Blender's matrix and shift for that view), as Cycles renders it
    with the same lighting through the node path (the right eye was left
    empty)."""
    scene = _startup((40, 30))
    bpy.data.materials["Material"].fixed_function.enabled = True
    scene.render.use_multiview = True
    scene.render.views_format = "STEREO_3D"
    stereo = scene.camera.data.stereo
    stereo.convergence_mode, stereo.pivot, stereo.interocular_distance = convergence, "CENTER", 0.4
    bpy.ops.fixed_function.sync()
    eyes = {}
    for engine in ("CYCLES", engine_check.ENGINE):
        scene.render.engine = engine
        scene.render.filepath = str(tmp_path / f"{engine}.exr")
        bpy.ops.render.render(write_still=True, scene=scene.name)  # one file per view: NAME_L, NAME_R
        eyes[engine] = [harness.read_exr_passes(tmp_path / f"{engine}_{v}.exr") for v in "LR"]
    (cycles_left, cycles_right), (left, right) = eyes["CYCLES"], eyes[engine_check.ENGINE]
    assert np.abs(harness.combined(left) - harness.combined(right)).max() > 0.1  # two eyes, two images
    for ours, cycles in ((left, cycles_left), (right, cycles_right)):
        image, reference = harness.combined(ours), harness.combined(cycles)
        cube, drawn = engine_check.depth_pass(cycles) < 1e10, engine_check.depth_pass(ours) < 1e10
        assert (drawn != cube).sum() <= 3  # a silhouette through a pixel centre, Cycles 0.005 px off it
        interior = compare.interior_mask(cube & drawn) | compare.interior_mask(~cube & ~drawn)
        assert np.all(image[..., 3] == 1.0) and compare.interior_mask(cube).sum() > 80
        assert np.abs(image[..., :3] - reference[..., :3]).max(axis=-1)[interior].max() <= PIXEL_BOUND
    assert not _report().problems


def _aspect_scene(aspect_x=2.0):
    scene = _startup((40, 30))
    scene.render.pixel_aspect_x = aspect_x
    material = bpy.data.materials["Material"]
    material.fixed_function.enabled = True
    material.fixed_function.shade_model = "PIXEL"
    return scene


def test_pixel_aspect_draws_as_cycles_and_the_oracle(ff, tmp_path):
    """Aspect X = 2: the engine's projection is Cycles' (Blender's view
    frame, pixel aspect in it), within the bound of Cycles' image through the
    node path and of the oracle; the EXR the comparison writes is one that
    Blender can write with that aspect (its multilayer file was refused)."""
    scene = _aspect_scene()
    bpy.ops.fixed_function.sync()
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    oracle = engine_check.oracle_errors(scene, image, passes)
    assert oracle["interior"] > 150 and oracle["max"] <= PIXEL_BOUND
    cycles, _depth = _render(scene, tmp_path / "cycles.exr", "CYCLES")
    surface = compare.interior_mask(engine_check.depth_pass(passes) < 1e10)
    assert np.abs(image[..., :3] - cycles[..., :3]).max(axis=-1)[surface].max() <= PIXEL_BOUND
    scene.render.pixel_aspect_x = 1.0
    square, _passes, _seconds = engine_check.render(scene, tmp_path / "square.exr")
    assert np.abs(square - image).max() > 0.1  # the aspect changes the image


@pytest.mark.parametrize("engine", ["FIXED_FUNCTION", "CYCLES"])
def test_check_of_a_frame_with_a_pixel_aspect(ff, tmp_path, engine):
    """render.py --check on a file with Aspect X = 2: compared and within
    the bound (it ended in an internal error through the engine, "render
    failed" through Cycles)."""
    from devtools import runs
    _aspect_scene()
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "aspect.blend"), copy=True)
    result = runs.run("aspect.blend", "--engine", engine, "--check", "--json", "-", "-o", "out/f", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    (frame,) = json.loads(result.stdout)["frames"]
    assert frame["compared_pixels"] > 150 and frame["max_error"] <= PIXEL_BOUND


def test_samples_above_1024_are_drawn(ff, tmp_path):
    """--samples 5000 drew 1024 while the JSON said 5000: the engine draws
    up to Cycles' limit, the number asked."""
    scene = _startup((4, 4))
    scene.fixed_function_render.samples = 1500
    assert scene.fixed_function_render.samples == 1500
    _render(scene, tmp_path / "many.exr")
    assert _report().timings["samples"] == 1500
    from bl_ext.user_default.fixed_function.addon import render_settings
    scene.eevee.taa_render_samples = 16  # the batch's JSON said EEVEE's number for the engine
    assert render_settings.settings_summary(scene)["samples"] == 1500


def test_the_compile_line_is_short_with_a_hundred_lights(ff, tmp_path, no_auto_sync):
    """A hundred lights of several kinds: the compile line is one short line
    (the key, how many lights, the time), never their every term (it was
    cut before the time in Blender's report)."""
    from bl_ext.user_default.fixed_function.addon import sync
    from devtools import scenes
    scene = _startup((8, 8))
    bpy.data.objects.remove(bpy.data.objects["Light"])
    with sync.deferred(scene):  # the startup material draws as GL's default one: no tree to build
        for number in range(100):
            kind = ("POINT", "SPOT", "SUN")[number % 3]
            light = scenes.add_light(scene, kind, (math.cos(number), math.sin(number), 3.0), name=f"L{number:03d}",
                                     quadratic_attenuation=0.01 * (number % 2), color=(0.01, 0.01, 0.01))
            light.data.fixed_function.ambient = (0.0, 0.0, 0.0) if number % 5 else (0.01, 0.01, 0.01)
        scene.fixed_function.cull_threshold = 0.0
    _render(scene, tmp_path / "lights.exr")
    (line,) = [line for line in _report().lines() if line.startswith("compiled")]
    assert "100 lights" in line and line.endswith(" ms") and len(line) <= 100, line

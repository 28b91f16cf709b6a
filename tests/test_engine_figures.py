"""Every figure of the course (examples/main_job.py) rendered by the engine
against the same figure through the node path in Cycles, and the image
texture's interpolation and extension against Cycles'.

Cycles samples within 0.005 pixel of each centre (a box filter of 0.01),
the engine at the centre, so each pixel's bound is 1e-4, plus the culling
threshold the node path uses, plus how much the colour changes over that
sample box (``devtools.engine_check.cycles_errors``); pixels at a
silhouette, another object or a GL_FLAT face's edge are counted apart."""

from __future__ import annotations

import sys

import bpy
import numpy as np
import pytest

from devtools import engine_check, harness

sys.path.insert(0, str(harness.ROOT / "examples"))

import main_job
import scenes as examples

SIZE = 48
#: Every panel of every figure: the first of each in the default run, the
#: others (variants of the same figure) under -m slow.
PANELS = [pytest.param(figure, label, name, params, id=f"{figure}-{label or 'panel'}",
                       marks=() if number == 0 else pytest.mark.slow)
          for figure, (_caption, panels) in main_job.figures().items()
          for number, (label, name, params) in enumerate(panels)]


@pytest.mark.parametrize("figure, label, name, params", PANELS)
def test_every_figure_is_the_node_paths_in_cycles(ff, tmp_path, figure, label, name, params):
    params = dict(params)
    frame = params.pop("frame", None)
    scene = harness.new_scene()
    scene.render.resolution_x = scene.render.resolution_y = SIZE * main_job.SIZE_SCALE.get(figure, 1)
    examples.SCENES[name](scene, **params)
    harness.configure_exact_render(scene, scene.render.resolution_x, scene.render.resolution_y)
    if frame is not None:
        scene.frame_set(frame)
    errors = engine_check.cycles_errors(scene, tmp_path)
    print(f"{figure} {label}: max {errors['max']:.2e} over {errors['interior']} interior pixels, "
          f"{errors['edge']} edge pixels apart")
    assert errors["interior"] > 0.3 * (errors["image"][..., 3] > 0.5).sum()
    assert errors["over_bound"] == 0, errors["excess"]
    assert errors["coverage_differs"] <= 6


def _texture_scene(interpolation, extension):
    """A plane whose UVs run from -0.6 to 1.6 over a small random float
    image, modulated, lit by a sun."""
    from devtools import scenes
    scene = harness.new_scene()
    camera = scenes.add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0))
    camera.data.type, camera.data.ortho_scale = "ORTHO", 4.2
    material = scenes.ff_material("Image", texture_mode="MODULATE", diffuse=(0.9, 0.9, 0.9),
                                  ambient=(0.0, 0.0, 0.0))
    plane = scenes.add_plane(scene, material, size=4.0, subdivisions=1)
    uv = plane.data.uv_layers.new(name="UVMap").data
    for loop, item in zip(plane.data.loops, uv):
        co = plane.data.vertices[loop.vertex_index].co
        item.uv = (co.x / 4.0 * 2.2 + 0.5, co.y / 4.0 * 2.2 + 0.5)
    image = bpy.data.images.new("Random", 4, 3, float_buffer=True)
    rng = np.random.default_rng(7)
    image.pixels.foreach_set(np.c_[rng.uniform(0.1, 1.0, (12, 3)), np.ones(12)].astype(np.float32).ravel())
    scenes.add_light(scene, "SUN", (0.3, -0.2, 3.0))
    bpy.ops.fixed_function.sync()
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image, node.interpolation, node.extension = image, interpolation, extension
    examples.link_texture(material, node.outputs["Color"])
    harness.configure_exact_render(scene, 64, 64)
    return scene


@pytest.mark.parametrize("interpolation", ["Closest", "Linear", "Cubic"])
@pytest.mark.parametrize("extension", ["REPEAT", "EXTEND", "CLIP", "MIRROR"])
def test_image_texture_reads_as_in_cycles(ff, tmp_path, interpolation, extension):
    scene = _texture_scene(interpolation, extension)
    errors = engine_check.cycles_errors(scene, tmp_path, jump=0.02 if interpolation == "Closest" else None)
    assert errors["interior"] > 1000
    assert errors["over_bound"] == 0, errors["excess"]
    from bl_ext.user_default.fixed_function.addon.engine import report
    assert not report.last_report.problems

"""Blending in the render engine (OpenGL 2.1 section 4.1.8), drawn back to
front per fragment by depth peeling: the engine's image against the
oracle's composite (every surface along the pixel's ray in depth order,
down to the first opaque one), which Cycles' transparency matches
(``test_blend.py``)."""

import numpy as np
import pytest

from devtools import compare, engine_check, harness, oracle_adapter
from test_blend import BLENDS, layered

TOLERANCE = 1e-4


def engine_against_oracle(scene, path, background=(0.0, 0.0, 0.0)):
    """The engine's image, the oracle's composite at the pixel centres, its
    interior pixels (covered, away from an edge) and the max error there."""
    import oracle
    image, passes, _seconds = engine_check.render(scene, path)
    reference = oracle_adapter.oracle_scene(scene)
    centre = np.array([[0.5, 0.5]])
    colour, hit, ambiguous = oracle.composite(oracle.without_discarded(reference.mesh, reference.materials),
                                              reference.camera, centre, reference.materials,
                                              reference.lights_per_material, reference.scene,
                                              lambda s: engine_check.texture_input(reference, s), background)
    shape = (reference.camera.height, reference.camera.width)
    colour, hit, ambiguous = colour.reshape(shape + (3,)), hit.reshape(shape), ambiguous.reshape(shape)
    interior = compare.interior_mask(hit) & ~ambiguous
    err = np.abs(image[..., :3] - colour).max(axis=-1)
    return image, passes, colour, interior, err


@pytest.mark.parametrize("blend", BLENDS)
def test_each_blend_is_the_oracles_composite(ff, tmp_path, blend):
    from bl_ext.user_default.fixed_function.addon.engine import report
    scene = harness.new_scene()
    layered(scene, blend)
    image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / "engine.exr")
    print(f"engine {blend}: max {err[interior].max():.2e} over {int(interior.sum())} px, all {err.max():.2e}")
    assert np.isfinite(image).all() and interior.sum() > 1000
    assert err[interior].max() <= TOLERANCE
    assert not [line for line in report.last_report.problems if "Blend" in line], report.last_report.problems


@pytest.mark.parametrize("front, middle", [("ALPHA", "MULTIPLY"), ("ADD", "ALPHA"), ("MULTIPLY", "PREMULTIPLIED"),
                                           ("PREMULTIPLIED", "ADD")])
def test_mixed_blends_in_one_pixel_each_with_its_own_factors(ff, tmp_path, front, middle):
    """Two blends over one pixel: each layer composited with its own
    factors, back to front (GL's formula written out at the centre)."""
    from test_blend import gl_blend
    scene = harness.new_scene()
    layered(scene, front, middle_blend=middle)
    image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / "engine.exr")
    print(f"engine {front} over {middle}: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert interior.sum() > 1000 and err[interior].max() <= TOLERANCE
    back, middle_colour, front_colour = (np.array(c) for c in ((0.3, 0.3, 0.8), (0.1, 0.5, 0.4), (0.6, 0.3, 0.1)))
    both = gl_blend(front, front_colour, 0.4, gl_blend(middle, middle_colour, 0.7, back))
    assert np.abs(image[24, 24, :3] - both).max() < 1e-6, (image[24, 24], both)


def _without_back(scene):
    import bpy
    bpy.data.objects.remove(scene.objects["Back"])


@pytest.mark.parametrize("blend", BLENDS)
def test_blended_over_the_world_background(ff, tmp_path, blend):
    """No opaque surface behind: the blended planes over the world's colour
    (film not transparent), alpha 1 everywhere, the Depth pass Cycles'
    'nothing' (1e10) where only blended surfaces are."""
    scene = harness.new_scene()
    layered(scene, blend)
    _without_back(scene)
    scene.render.film_transparent = False
    world = (0.2, 0.1, 0.05)
    scene.world.color = world
    image, passes, colour, interior, err = engine_against_oracle(scene, tmp_path / "engine.exr", world)
    print(f"engine {blend} over the world: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert interior.sum() > 500 and err[interior].max() <= TOLERANCE
    assert np.abs(image[2, 2] - (*world, 1.0)).max() < 1e-6  # nothing at all: the world
    assert (image[..., 3] == 1.0).all()
    assert engine_check.depth_pass(passes)[24, 24] == pytest.approx(1e10)


def test_alpha_with_a_transparent_film_is_cycles(ff, tmp_path):
    """Film Transparent: the engine's alpha is 1 minus the mean of the
    transparency the layers leave (T, per channel, multiplied along the
    ray), as Cycles' film writes it; the colour is premultiplied (nothing
    behind adds nothing).  Checked against Cycles for each blend."""
    for blend in BLENDS:
        scene = harness.new_scene()
        layered(scene, blend)
        _without_back(scene)
        image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / f"engine_{blend}.exr")
        import bpy
        scene.render.engine = "CYCLES"
        bpy.ops.fixed_function.sync()
        cycles_passes, _seconds = harness.render_passes(scene, tmp_path / f"cycles_{blend}.exr")
        cycles = harness.combined(cycles_passes)
        inner = interior  # covered by a plane in the oracle (an Add plane leaves Cycles' alpha 0)
        alpha_err = np.abs(image[..., 3] - cycles[..., 3])[inner]
        print(f"{blend}: alpha against Cycles max {alpha_err.max():.2e} over {int(inner.sum())} px")
        assert inner.sum() > 500 and alpha_err.max() <= TOLERANCE and err[interior].max() <= TOLERANCE
        front_only = {"ALPHA": 0.4, "ADD": 0.0, "MULTIPLY": 1.0 - np.mean((0.6, 0.3, 0.1)), "PREMULTIPLIED": 0.4}
        assert image[24, 8, 3] == pytest.approx(front_only[blend], abs=1e-6)
        assert image[2, 2, 3] == 0.0


def test_blended_surfaces_write_no_depth_and_the_opaque_depth_stays(ff, tmp_path):
    """The Depth pass holds the nearest opaque surface's distance (blended
    ones are drawn with depth writes off, as GL's depth mask)."""
    scene = harness.new_scene()
    layered(scene, "ALPHA")
    image, passes, _colour, _interior, _err = engine_against_oracle(scene, tmp_path / "engine.exr")
    assert engine_check.depth_pass(passes)[24, 24] == pytest.approx(6.0, abs=1e-5)  # the back plane, 6 away


def test_alpha_test_on_a_blended_material(ff, tmp_path):
    """The alpha test discards before blending: the middle plane's fragments
    fail theirs (alpha 0.7 not LESS than 0.5) and leave no layer, the
    front's pass theirs (0.4 GREATER than 0.3) and blend."""
    from test_blend import gl_blend
    scene = harness.new_scene()
    front, middle = layered(scene, "ALPHA")
    front.fixed_function.alpha_test, front.fixed_function.alpha_reference = "GREATER", 0.3
    middle.fixed_function.alpha_test, middle.fixed_function.alpha_reference = "LESS", 0.5
    image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / "engine.exr")
    print(f"engine alpha test and blend: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert interior.sum() > 1000 and err[interior].max() <= TOLERANCE
    expected = gl_blend("ALPHA", np.array((0.6, 0.3, 0.1)), 0.4, np.array((0.3, 0.3, 0.8)))
    assert np.abs(image[24, 24, :3] - expected).max() < 1e-6


@pytest.mark.parametrize("blend", ["ALPHA", "ADD"])
def test_fog_on_blended_layers(ff, tmp_path, blend):
    """Fog is applied to each fragment before its blend (GL: fog, then the
    per-fragment operations): each layer fogged at its own distance."""
    scene = harness.new_scene()
    layered(scene, blend, middle_blend="MULTIPLY")
    fog = scene.fixed_function
    fog.fog_mode, fog.fog_start, fog.fog_end, fog.fog_color = "LINEAR", 4.0, 7.0, (0.3, 0.45, 0.6)
    image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / "engine.exr")
    print(f"engine fog {blend}: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert interior.sum() > 1000 and err[interior].max() <= TOLERANCE
    unfogged = harness.new_scene()
    layered(unfogged, blend, middle_blend="MULTIPLY")
    plain, _passes, _seconds = engine_check.render(unfogged, tmp_path / "plain.exr")
    assert np.abs(plain[24, 24, :3] - image[24, 24, :3]).max() > 0.05  # the fog shows


def test_more_layers_than_blend_layers_is_one_line_and_the_nearest_drawn(ff, tmp_path):
    """Blend Layers 1: where both planes are, only the nearest (the front)
    is drawn, over the opaque plane behind, and the report says how many
    pixels and layers; Blend Layers 2 draws both and says nothing."""
    from bl_ext.user_default.fixed_function.addon.engine import report
    from test_blend import gl_blend
    scene = harness.new_scene()
    layered(scene, "ALPHA")
    scene.fixed_function_render.blend_layers = 1
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "one.exr")
    lines = [line for line in report.last_report.problems if line.startswith("Blend Layers")]
    assert len(lines) == 1, report.last_report.problems
    line = lines[0]
    over = int(line.split(": ")[1].split(" pixels")[0])
    assert 100 < over < 48 * 48 and "(up to 2)" in line and "up to 1 farther ones left out" in line, line
    front_over_back = gl_blend("ALPHA", np.array((0.6, 0.3, 0.1)), 0.4, np.array((0.3, 0.3, 0.8)))
    assert np.abs(image[24, 24, :3] - front_over_back).max() < 1e-6
    scene.fixed_function_render.blend_layers = 2
    _image, _passes, _seconds = engine_check.render(scene, tmp_path / "two.exr")
    assert not [line for line in report.last_report.problems if line.startswith("Blend Layers")]
    scene.fixed_function_render.blend_layers, scene.fixed_function_render.samples = 1, 2
    scene.render.use_motion_blur = True  # each sample its own frame: the line all the same
    _image, _passes, _seconds = engine_check.render(scene, tmp_path / "blurred.exr")
    assert [line for line in report.last_report.problems if line.startswith("Blend Layers 1:")]


def test_startup_scene_with_its_material_set_to_alpha(ff, tmp_path):
    """Blender's startup file, its Material given fixed-function lighting
    with Blend Alpha and Alpha 0.5: the cube's near and far faces are two
    layers over the world, as the oracle composites them."""
    import bpy
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    material = bpy.data.materials["Material"]
    material.fixed_function.enabled = True
    material.fixed_function.blend, material.fixed_function.alpha = "ALPHA", 0.5
    harness.configure_exact_render(scene, 64, 48)
    image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / "startup.exr")
    print(f"engine startup cube, Alpha: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert interior.sum() > 300 and err[interior].max() <= TOLERANCE
    assert 0.0 < image[24, 32, 3] < 1.0  # seen through, over a transparent film


def test_a_holdout_with_a_blended_material_hides_what_is_behind(ff, tmp_path):
    """A holdout draws its material unblended: transparent black, hiding
    the planes behind it (as it does for an opaque material)."""
    scene = harness.new_scene()
    layered(scene, "ALPHA")
    scene.objects["Front"].is_holdout = True
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "holdout.exr")
    assert np.abs(image[24, 12]).max() == 0.0  # the front plane alone over the back one
    assert np.abs(image[24, 38, :3]).max() > 0.1  # the middle plane where the front is not


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_per_vertex_programs_blend_too(ff, tmp_path, shade_model):
    """The per-vertex programs peel and blend as the per-pixel one (the
    planes' emission is their whole colour: per vertex it is the same)."""
    scene = harness.new_scene()
    front, middle = layered(scene, "ALPHA", middle_blend="ADD")
    front.fixed_function.shade_model = middle.fixed_function.shade_model = shade_model
    image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / "engine.exr")
    print(f"engine {shade_model} Alpha over Add: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert interior.sum() > 1000 and err[interior].max() <= TOLERANCE


def test_the_viewport_blends_as_f12(ff, tmp_path):
    """Rendered shading draws the blended layers as F12 does (the same
    peeling, one sample a redraw)."""
    from test_engine_viewport import BOUND, Viewport
    scene = harness.new_scene()
    layered(scene, "ALPHA", middle_blend="MULTIPLY")
    scene.fixed_function_render.samples = 2
    f12, _passes, _seconds = engine_check.render(scene, tmp_path / "f12.exr")
    view = Viewport(scene, scene.camera, (48, 48))
    try:
        image, _count = view.converge()
    finally:
        view.close()
    assert np.abs(image - f12).max() <= BOUND
    assert np.abs(image[24, 24, :3] - image[24, 44, :3]).max() > 0.05  # the layers show


def test_an_imported_gltf_with_alpha_blend(ff, tmp_path):
    """A real file: Blender's glTF importer's alphaMode BLEND (the texture's
    alpha times the factor), converted by From Principled BSDF (Blend Alpha,
    Modulate), lit by a sun over an opaque plane: the engine blends the
    texture's alpha per texel column as the oracle composites it."""
    import json

    import bpy

    from devtools import scenes
    from test_fragment_alpha import gltf_mask_plane
    scene = harness.new_scene()
    path = gltf_mask_plane(tmp_path)
    gltf = json.loads(path.read_text())
    gltf["materials"][0]["alphaMode"] = "BLEND"
    del gltf["materials"][0]["alphaCutoff"]
    path.write_text(json.dumps(gltf))
    assert bpy.ops.import_scene.gltf(filepath=str(path)) == {"FINISHED"}
    leaf = bpy.data.objects["Leaf"]
    material = leaf.active_material
    leaf.location = (0.0, 0.0, 0.5)
    scenes.add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), lens=50)
    scenes.add_plane(scene, scenes.ff_material("Back", diffuse=(0.1, 0.7, 0.2)), size=4.0, name="Back")
    scenes.add_light(scene, "SUN", location=(1.0, -1.0, 4.0), name="Sun")
    harness.configure_exact_render(scene, 48, 48)
    with bpy.context.temp_override(material=material, scene=scene):
        assert bpy.ops.fixed_function.apply_preset(preset="CONVERT_PRINCIPLED") == {"FINISHED"}
    assert (material.fixed_function.blend, material.fixed_function.texture_mode) == ("ALPHA", "MODULATE")
    image, _passes, _colour, interior, err = engine_against_oracle(scene, tmp_path / "engine.exr")
    print(f"engine glTF BLEND: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert interior.sum() > 1000 and err[interior].max() <= TOLERANCE
    assert len({tuple(np.round(image[24, x, :3], 3)) for x in range(14, 34)}) >= 3  # the alpha ramp shows


def test_blended_surfaces_hidden_behind_an_opaque_one_change_nothing(ff, tmp_path):
    """Blended planes behind the opaque one: no layer in front of it, the
    frame as without them, and no line."""
    from bl_ext.user_default.fixed_function.addon.engine import report
    scene = harness.new_scene()
    layered(scene, "ADD")
    plain, _passes, _seconds = engine_check.render(scene, tmp_path / "in_front.exr")
    for name in ("Front", "Middle"):
        scene.objects[name].location.z -= 2.0  # now below the back plane, seen from above
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "behind.exr")
    assert report.last_report.timings["blend_layers"] == 0
    assert np.abs(image - plain).max() > 0.1  # (they showed in front)
    for y, x in ((24, 24), (24, 12), (24, 36)):
        assert np.abs(image[y, x] - (0.3, 0.3, 0.8, 1.0)).max() < 1e-6
    assert not [line for line in report.last_report.problems if "Blend" in line]


def test_coincident_blended_faces_are_one_layer(ff, tmp_path):
    """A second blended plane exactly on the front one: the two are one
    layer (the depth test keeps one of them, as GL's does for coincident
    faces), drawn over the layers behind; neither is lost with what is
    behind it (their two fragments count as two, one layer is peeled)."""
    from devtools import scenes
    from test_blend import gl_blend
    scene = harness.new_scene()
    layered(scene, "ALPHA")
    twin = scenes.ff_material("Twin", diffuse=(0.0, 0.0, 0.0), ambient=(0.0, 0.0, 0.0), emission=(0.2, 0.7, 0.9),
                              alpha=0.5, blend="ALPHA")
    scenes.add_plane(scene, twin, location=(-0.4, 0.0, 1.0), size=1.6, name="Twin")
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "twin.exr")
    back, middle = np.array((0.3, 0.3, 0.8)), gl_blend("ALPHA", np.array((0.1, 0.5, 0.4)), 0.7,
                                                        np.array((0.3, 0.3, 0.8)))
    fronts = [(np.array((0.6, 0.3, 0.1)), 0.4), (np.array((0.2, 0.7, 0.9)), 0.5)]
    for (y, x), behind in (((24, 10), back), ((24, 24), middle)):
        options = [gl_blend("ALPHA", colour, alpha, behind) for colour, alpha in fronts]
        assert min(np.abs(image[y, x, :3] - option).max() for option in options) < 1e-6, (image[y, x], options)


def test_samples_average_the_composite_over_the_same_offsets(ff, tmp_path):
    """4 samples: each is peeled on its own and the four averaged, as the
    oracle's composite averaged over the same sub-pixel offsets (the
    planes' edges antialiased)."""
    import oracle
    from bl_ext.user_default.fixed_function.core.projection import sample_offsets
    scene = harness.new_scene()
    layered(scene, "ALPHA", middle_blend="ADD")
    scene.fixed_function_render.samples = 4
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "aa.exr")
    reference = oracle_adapter.oracle_scene(scene)
    offsets = sample_offsets(4)
    grid = np.stack([0.5 + offsets[:, 0], 0.5 - offsets[:, 1]], axis=1)
    colour, hit, ambiguous = oracle.composite(reference.mesh, reference.camera, grid, reference.materials,
                                              reference.lights_per_material, reference.scene)
    shape = (len(grid), reference.camera.height, reference.camera.width)
    mean = colour.reshape(shape + (3,)).mean(axis=0)
    inner = compare.interior_mask(hit.reshape(shape).all(axis=0)) & ~ambiguous.reshape(shape).any(axis=0)
    err = np.abs(image[..., :3] - mean).max(axis=-1)
    edges = np.ptp(colour.reshape(shape + (3,)), axis=0).max(axis=-1) > 0.01  # the samples see apart
    print(f"engine 4 samples: max {err[inner].max():.2e} over {int(inner.sum())} px")
    assert inner.sum() > 800 and err[inner].max() <= TOLERANCE and (inner & edges).sum() > 20

"""The alpha test (OpenGL 2.1 section 4.1.4) on the material's diffuse
alpha: each function exactly at the reference, at alpha 0 and 1 and with a
NaN alpha, in the plan, in Cycles (a Transparent BSDF where the test fails:
what is behind shows) and in the render engine (the fragment is discarded),
each against the oracle, which casts its rays past discarded surfaces."""

import math

import bpy
import numpy as np
import pytest

from devtools import harness, scenes
from devtools.compare import BOUNDS

FUNCTIONS = ("NEVER", "LESS", "EQUAL", "LEQUAL", "GREATER", "NOTEQUAL", "GEQUAL", "ALWAYS")
#: (alpha, reference): below, at and above, and GL's ends
EDGES = ((0.25, 0.5), (0.5, 0.5), (0.75, 0.5), (0.0, 0.0), (1.0, 1.0), (0.0, 1.0), (1.0, 0.0))


def gl_passes(function, alpha, reference):
    """GL's comparison, written out here (not the code under test)."""
    return {"NEVER": False, "LESS": alpha < reference, "EQUAL": alpha == reference, "LEQUAL": alpha <= reference,
            "GREATER": alpha > reference, "NOTEQUAL": alpha != reference, "GEQUAL": alpha >= reference,
            "ALWAYS": True, "NONE": True}[function]


@pytest.mark.parametrize("function", FUNCTIONS)
def test_the_plan_tests_alpha_as_gl_at_every_edge(function):
    from core.lighting import MaterialParams, SceneParams, material_key
    from core.plan import evaluate_outputs, material_program, number_input, numbers
    from core.sockets import S
    for alpha, reference in EDGES + ((math.nan, 0.5), (math.nan, 1.0)):
        material = MaterialParams("M", alpha=alpha, alpha_test=function, alpha_reference=reference)
        key = material_key(material, [], SceneParams())
        program = material_program(key).program
        inputs = {number_input(*k): v for k, v in numbers(key, material, [], SceneParams()).items()}
        inputs[S.POSITION] = np.zeros((1, 3))
        passed = float(np.asarray(evaluate_outputs(program, inputs).get(S.PASS, 1.0)).reshape(-1)[0])
        expected = gl_passes(function, 1.0 if math.isnan(alpha) else alpha, reference)  # NaN alpha reads 1
        assert passed == float(expected), (function, alpha, reference)


def two_spheres(scene, front_alpha, function, reference, size=40):
    """A red sphere in front of a green one that always passes: where the
    front one is discarded, the back one shows."""
    scenes.add_camera(scene, location=(0.0, -6.0, 0.0), lens=45)
    front = scenes.ff_material("Front", diffuse=(0.8, 0.2, 0.1), ambient=(0.2, 0.1, 0.1))
    front.fixed_function.alpha = front_alpha
    front.fixed_function.alpha_test = function
    front.fixed_function.alpha_reference = reference
    back = scenes.ff_material("Back", diffuse=(0.1, 0.7, 0.2))
    scenes.add_sphere(scene, front, location=(0.0, -1.5, 0.0), segments=24, rings=12)
    scenes.add_sphere(scene, back, location=(0.4, 1.5, 0.2), segments=24, rings=12)
    scenes.add_light(scene, "SUN", location=(1.0, -3.0, 3.0), name="Sun")
    harness.configure_exact_render(scene, size, size)
    return front


CYCLES_CASES = [("GEQUAL", 0.5, 0.5), ("GREATER", 0.5, 0.5), ("LESS", 0.0, 0.0), ("LEQUAL", 0.0, 0.0),
                ("EQUAL", 1.0, 1.0), ("NOTEQUAL", 1.0, 1.0), ("NEVER", 1.0, 0.0), ("ALWAYS", 0.0, 1.0)]


@pytest.mark.parametrize("osl", [False, pytest.param(True, marks=pytest.mark.slow)], ids=["svm", "osl"])
@pytest.mark.parametrize("function, alpha, reference", CYCLES_CASES)
def test_cycles_discards_as_gl_and_shows_what_is_behind(scene, tmp_path, function, alpha, reference, osl):
    """Against the oracle's rays, which go past a discarded surface (the
    AOVs that measure at Cycles' own shading points add up over the
    transparent hits, so the ray cast measures here)."""
    from devtools import compare, oracle_adapter
    front = two_spheres(scene, alpha, function, reference, size=64)
    scene.cycles.shading_system = osl
    bpy.ops.fixed_function.sync()
    assert any(n.bl_idname == "ShaderNodeScript" for n in front.node_tree.nodes) == osl
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    image = harness.combined(passes)
    ref, coverage, ambiguous = oracle_adapter.oracle_scene(scene).render()
    hit = image[..., 3] > 0.5
    interior = compare.interior_mask(hit) & (coverage == 1) & ~ambiguous
    err = np.abs(image[..., :3] - ref).max(axis=-1)
    front_pixels = (ref[..., 0] > ref[..., 1]) & (coverage == 1)  # the oracle's red sphere
    shown = gl_passes(function, alpha, reference)
    print(f"{function} {alpha} vs {reference}: ray interior {err[interior].max():.2e} over {int(interior.sum())} px, "
          f"front sphere {int(front_pixels.sum())} px")
    assert np.isfinite(image).all() and interior.sum() > 150
    assert err[interior].max() <= BOUNDS["RAY_INTERIOR"]  # the pixel centre against Cycles' sample
    assert (front_pixels.sum() > 100) == shown


@pytest.mark.parametrize("function, alpha, reference", CYCLES_CASES)
def test_engine_discards_as_gl(ff, tmp_path, function, alpha, reference):
    from devtools import engine_check
    scene = harness.new_scene()
    two_spheres(scene, alpha, function, reference, size=64)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.oracle_errors(scene, image, passes)
    red = (image[..., 0] > image[..., 1]) & (image[..., 3] > 0.5)
    print(f"engine {function} {alpha} vs {reference}: max {errors['max']:.2e} over {errors['interior']} px")
    assert errors["finite"] and errors["interior"] > 200 and errors["max"] <= BOUNDS["FIXED_FUNCTION"]
    assert (red.sum() > 100) == gl_passes(function, alpha, reference)


def test_a_material_without_a_test_gets_no_node_more(scene):
    from bl_ext.user_default.fixed_function.nodes import tags
    front = two_spheres(scene, 0.5, "NONE", 0.5)
    bpy.ops.fixed_function.sync()
    count = len(tags.generated_nodes(front.node_tree))
    front.fixed_function.alpha_test = "ALWAYS"  # passes every fragment: nothing to build
    assert len(tags.generated_nodes(front.node_tree)) == count
    front.fixed_function.alpha_test = "GEQUAL"
    assert len(tags.generated_nodes(front.node_tree)) == count + 5  # the test, Transparent BSDF and the mix


def test_keyframed_alpha_renders_with_no_sync(scene, tmp_path, no_auto_sync):
    """Alpha keyframed across the reference: frame 1 draws the front
    sphere, frame 3 discards it, with one sync on frame 1."""
    front = two_spheres(scene, 0.8, "GEQUAL", 0.5)
    for frame, alpha in ((1, 0.8), (3, 0.2)):
        front.fixed_function.alpha = alpha
        front.fixed_function.keyframe_insert("alpha", frame=frame)
    scene.frame_set(1)
    bpy.ops.fixed_function.sync()
    images = []
    for frame in (1, 3):
        scene.frame_set(frame)
        passes, _seconds = harness.render_passes(scene, tmp_path / f"f{frame}.exr")
        images.append(harness.combined(passes))
    red = [((im[..., 0] > im[..., 1]) & (im[..., 3] > 0.5)).sum() for im in images]
    assert red[0] > 100 and red[1] == 0, red


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
@pytest.mark.parametrize("function, alpha, reference", [("GEQUAL", 0.6, 0.5), ("LESS", 0.6, 0.5),
                                                        ("NOTEQUAL", 0.0, 0.0)])
def test_engine_per_vertex_alpha_test_is_mesas(ff, tmp_path, shade_model, function, alpha, reference):
    """GL_ALPHA_TEST with glAlphaFunc and the diffuse alpha in Mesa's own
    pipeline against the engine's per-vertex frames.  Not at an alpha
    strictly between 0 and 1 equal to the reference: Mesa interpolates the
    vertices' alpha, and the barycentric weights' sum can bring 0.5 an ulp
    below itself, where the engine reads the material's alpha as it is.
    Nor EQUAL at 0: Mesa's llvmpipe discards alpha 0 there (and under
    NOTEQUAL 0 too), where GL draws it, as the engine and Cycles do."""
    from devtools import engine_check, mesa_pipeline
    if mesa_pipeline.available() is not None:
        pytest.skip(mesa_pipeline.available())
    scene = harness.new_scene()
    front = two_spheres(scene, alpha, function, reference)
    for material in (front, bpy.data.materials["Back"]):
        material.fixed_function.shade_model = shade_model
    harness.configure_exact_render(scene, 120, 90)
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.mesa_errors(scene, image, mesa_pipeline.context(120, 90))
    red = ((errors["mesa"][..., 0] > errors["mesa"][..., 1]) & (errors["mesa"][..., 3] > 0.5)).sum()
    print(f"{shade_model} {function}: max {errors['max']:.2e} over {errors['interior']} px, Mesa's red {red} px")
    assert errors["interior"] > 250 and errors["max"] <= BOUNDS["MESA"]
    assert (red > 100) == gl_passes(function, alpha, reference)


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_per_vertex_trees_discard_as_gl(scene, tmp_path, shade_model):
    """The per-vertex shader tree in Cycles: the front sphere discarded
    (Greater at the reference), the back one lit as the oracle lights it."""
    from devtools import vertex_adapter
    front = two_spheres(scene, 0.5, "GREATER", 0.5, size=48)
    for material in (front, bpy.data.materials["Back"]):
        material.fixed_function.shade_model = shade_model
    bpy.ops.fixed_function.sync()
    passes, _seconds = harness.render_passes(scene, tmp_path / "v.exr")
    image = harness.combined(passes)
    reference = vertex_adapter.vertex_scene(scene).render()
    hit = image[..., 3] > 0.5
    assert np.array_equal(hit, reference["hit"].reshape(hit.shape)) or \
        np.sum(hit != reference["hit"].reshape(hit.shape)) <= 10
    red = (image[..., 0] > image[..., 1]) & hit
    assert red.sum() == 0 and hit.sum() > 100


@pytest.mark.slow
@pytest.mark.parametrize("function, alpha, reference", [("GREATER", 0.5, 0.5), ("GEQUAL", 0.5, 0.5)])
def test_eevee_discards_as_gl(scene, tmp_path, function, alpha, reference):
    """EEVEE's Dithered method with the Transparent BSDF mixed by 0 or 1:
    the front sphere is gone or there, the back one shows as Cycles draws it."""
    two_spheres(scene, alpha, function, reference, size=48)
    bpy.ops.fixed_function.sync()
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    cycles = harness.combined(passes)
    harness.configure_exact_render(scene, 48, 48, engine="EEVEE")
    scene.render.use_high_quality_normals = True
    passes, _seconds = harness.render_passes(scene, tmp_path / "eevee.exr")
    eevee = harness.combined(passes)
    red = ((eevee[..., 0] > eevee[..., 1]) & (eevee[..., 3] > 0.5)).sum()
    from devtools.compare import interior_mask
    inner = interior_mask(cycles[..., 3] > 0.5) & interior_mask(eevee[..., 3] > 0.5)
    err = np.abs(eevee[..., :3] - cycles[..., :3]).max(axis=-1)[inner]
    print(f"EEVEE {function}: red {red} px, max against Cycles {err.max():.2e} over {inner.sum()} px")
    assert (red > 100) == gl_passes(function, alpha, reference)
    assert inner.sum() > 100 and err.max() <= BOUNDS["EEVEE"] + BOUNDS["CYCLES"]

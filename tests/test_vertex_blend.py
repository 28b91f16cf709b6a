"""Per-vertex lighting (GL_SMOOTH, GL_FLAT) with blending and glColor4's
alpha: the fragment's alpha is glColor's, interpolated from the corners
(SMOOTH) or the face's last corner's, GL's provoking vertex (FLAT).
Cycles' per-vertex trees against the per-vertex oracle's composite
(``oracle.vertex.composite``) of non-intersecting layered planes, and the
render engine's blended frames (per vertex, and per pixel under a sun)
against Mesa's own fixed-function pipeline drawing them sorted."""

import bpy
import numpy as np
import pytest

from devtools import harness, scenes

TOLERANCE = 1e-4
SIZE = 96
#: A GL_FLAT face is one colour: a neighbour further apart is another face.
FLAT_JUMP = 2e-5
#: Cycles' one sample lies within half its box filter (0.01 pixel) of the centre.
CYCLES_OFFSET = 0.005 * np.sqrt(2.0)


def neighbour_difference(image):
    """Each pixel's largest channel difference to its 8 neighbours."""
    h, w = image.shape[:2]
    padded = np.pad(image, ((1, 1), (1, 1), (0, 0)), mode="edge")
    largest = np.zeros((h, w))
    for dy in range(3):
        for dx in range(3):
            largest = np.maximum(largest, np.abs(padded[dy:dy + h, dx:dx + w] - image).max(axis=-1))
    return largest


def oracle_composite(scene):
    from devtools import vertex_adapter
    from oracle import vertex
    vs = vertex_adapter.vertex_scene(scene)
    colour, hit, ambiguous = vertex.composite(vs.mesh, vs.camera, np.array([[0.5, 0.5]]), vs.materials,
                                              vs.shade_models, vs.lights_per_material, vs.scene)
    shape = (SIZE, SIZE)
    return colour.reshape(shape + (3,)), hit.reshape(shape), ambiguous.reshape(shape)


@pytest.mark.parametrize("front", ["blend", "test", "test and blend"])
@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_cycles_per_vertex_reads_glcolor4s_alpha_as_gl(scene, tmp_path, shade_model, front):
    """The front plane blends (Alpha), tests (Greater or Equal 0.4) or
    both on glColor4's alpha.  Against the oracle's composite: within the
    bound away from the layers' edges (for FLAT, a face's edge: any
    neighbour apart), where the image changes by less than a sample's
    offset can move it.  (FLAT failed by 0.12 when the trees interpolated
    the attribute's alpha.)"""
    from devtools import compare
    material, _middle = scenes.lit_layers(scene, "ALPHA", shade_model, colour_alpha=True,
                                          middle_blend="PREMULTIPLIED", size=SIZE)
    if "test" in front:
        material.fixed_function.alpha_test, material.fixed_function.alpha_reference = "GEQUAL", 0.4
    if "blend" not in front:
        material.fixed_function.blend = "OPAQUE"
    bpy.ops.fixed_function.sync()
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    image = harness.combined(passes)
    reference, hit, ambiguous = oracle_composite(scene)
    gradient = neighbour_difference(reference)
    interior = compare.interior_mask(hit) & ~ambiguous & (gradient <= (FLAT_JUMP if shade_model == "FLAT" else 0.02))
    err = np.abs(image[..., :3] - reference).max(axis=-1)
    bound = TOLERANCE + CYCLES_OFFSET * gradient
    print(f"Cycles {shade_model} glColor4 alpha, {front}: max {err[interior].max():.2e} over {int(interior.sum())} px, "
          f"excess {(err - bound)[interior].max():.2e}")
    assert np.isfinite(image).all() and interior.sum() > (3000 if shade_model == "SMOOTH" else 1000)
    assert (err <= bound)[interior].all()



def test_cycles_flat_reads_a_non_finite_glcolor4_alpha_as_gl_defaults(scene, tmp_path):
    """NaN, +Inf and -Inf alphas on faces' last corners (set through the
    Python API): the face's alpha reads 1, 1 and 0 (a NaN as 1, then
    clamped, as the per-pixel trees read it), never a NaN in the render."""
    from devtools import compare
    scenes.lit_layers(scene, "ALPHA", "FLAT", colour_alpha=True, size=SIZE)
    colours = bpy.data.objects["Front"].data.color_attributes["Col"]
    for face in bpy.data.objects["Front"].data.polygons:
        last = colours.data[face.loop_start + face.loop_total - 1]
        last.color = (*last.color[:3], (float("nan"), float("inf"), float("-inf"), last.color[3])[face.index % 4])
    bpy.ops.fixed_function.sync()
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    image = harness.combined(passes)
    reference, hit, ambiguous = oracle_composite(scene)
    interior = compare.interior_mask(hit) & ~ambiguous & (neighbour_difference(reference) <= FLAT_JUMP)
    err = np.abs(image[..., :3] - reference).max(axis=-1)
    print(f"Cycles FLAT non-finite alphas: max {err[interior].max():.2e} over {int(interior.sum())} px")
    assert np.isfinite(image).all() and interior.sum() > 1000 and err[interior].max() <= TOLERANCE


def test_engine_check_composites_a_flat_faces_glcolor4_alpha(ff, tmp_path):
    """``--check`` through the engine on a blended FLAT frame whose alpha is
    glColor4's: the composite gives each face its last corner's alpha, so
    the blended pixels are compared (they were set apart), and the frame
    drawn with the corners' alpha interpolated (SMOOTH) is wrong."""
    from devtools import engine_check
    scene = harness.new_scene()
    front, middle = scenes.lit_layers(scene, "ALPHA", "FLAT", colour_alpha=True, middle_blend="PREMULTIPLIED",
                                      size=SIZE)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.check_frame(scene, image, passes)
    print(f"--check FLAT glColor4 alpha: max {errors['max']:.2e} over {errors['compared']} px, "
          f"{errors['blended']} blended; notes {errors['notes']}")
    assert not [n for n in errors["notes"] if "blends" in n], errors["notes"]
    assert errors["max"] <= TOLERANCE and errors["blended"] > 2000 and errors["coverage_differs"] == 0
    for material in (front, middle):
        material.fixed_function.shade_model = "SMOOTH"
    smooth, _passes, _seconds = engine_check.render(scene, tmp_path / "smooth.exr")
    for material in (front, middle):
        material.fixed_function.shade_model = "FLAT"
    assert engine_check.check_frame(scene, smooth, passes)["max"] > 0.05

BLENDS = ("ALPHA", "ADD", "MULTIPLY", "PREMULTIPLIED")
#: The engine's per-vertex frames against Mesa's pipeline: both float32.
MESA_BOUND = 1e-5


def _engine_layers(blend, shade_model, **options):
    scene = harness.new_scene()
    # a sun: per pixel lights each plane as per vertex does, so Mesa's
    # per-vertex pipeline is the per-pixel frame's reference too
    front, middle = scenes.lit_layers(scene, blend, shade_model, size=SIZE,
                                      light="SUN" if shade_model == "PIXEL" else "POINT", **options)
    return scene, front, middle


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT", "PIXEL"])
@pytest.mark.parametrize("blend", BLENDS)
def test_engine_blends_as_mesas_pipeline(ff, tmp_path, blend, shade_model):
    """The engine's blended frames (depth-peeled, per fragment) against
    Mesa's sorted ones, which are the same image on these planes."""
    from devtools import engine_check, mesa_pipeline
    if mesa_pipeline.available() is not None:
        pytest.skip(mesa_pipeline.available())
    scene, _front, _middle = _engine_layers(blend, shade_model)
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.mesa_errors(scene, image, mesa_pipeline.context(SIZE, SIZE))
    print(f"engine {blend} {shade_model}: max {errors['max']:.2e} over {errors['interior']} interior px, "
          f"edge max {errors['edge_max']:.1e}, coverage differs at {errors['coverage_differs']}")
    assert errors["interior"] > (1000 if shade_model == "FLAT" else 3000)
    assert errors["max"] <= MESA_BOUND


@pytest.mark.parametrize("case", ["glColor4 alpha", "alpha test", "fog"])
@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_engine_blends_glcolor4_alpha_tested_and_fogged_as_mesa(ff, tmp_path, shade_model, case):
    from devtools import engine_check, mesa_pipeline
    if mesa_pipeline.available() is not None:
        pytest.skip(mesa_pipeline.available())
    scene, front, middle = _engine_layers("ALPHA", shade_model, colour_alpha=case != "fog",
                                          middle_blend="PREMULTIPLIED")
    if case == "alpha test":
        front.fixed_function.alpha_test, front.fixed_function.alpha_reference = "GEQUAL", 0.4
        middle.fixed_function.blend = "ADD"
    if case == "fog":
        ff = scene.fixed_function
        ff.fog_mode, ff.fog_start, ff.fog_end, ff.fog_color = "LINEAR", 4.5, 6.5, (0.3, 0.45, 0.6)
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.mesa_errors(scene, image, mesa_pipeline.context(SIZE, SIZE))
    print(f"engine {case} {shade_model}: max {errors['max']:.2e} over {errors['interior']} interior px, "
          f"edge max {errors['edge_max']:.1e}, coverage differs at {errors['coverage_differs']}")
    assert errors["interior"] > (1000 if shade_model == "FLAT" else 3000)
    assert errors["max"] <= MESA_BOUND


@pytest.mark.parametrize("blend, two_sided", [("ALPHA", False), ("ADD", True), ("PREMULTIPLIED", True)])
def test_engine_draws_a_blended_sphere_as_mesa(ff, tmp_path, blend, two_sided):
    """A closed, convex blended object over an opaque plane, lit per vertex:
    its back half shows through its front (with two-sided lighting lit
    from behind), each fragment once per surface.  A convex object's
    triangles sorted by their centroids are back to front wherever they
    overlap, so Mesa's sorted image is the per-fragment one here too."""
    from devtools import engine_check, mesa_pipeline
    if mesa_pipeline.available() is not None:
        pytest.skip(mesa_pipeline.available())
    scene = harness.new_scene()
    scene.fixed_function.two_sided = two_sided
    scenes.add_camera(scene, location=(0.5, -5.0, 1.5), target=(0.0, 0.0, 0.0), lens=45)
    glass = scenes.ff_material("Glass", shade_model="SMOOTH", diffuse=(0.7, 0.5, 0.3), specular=(0.6, 0.6, 0.6),
                               shininess=32.0, ambient=(0.3, 0.3, 0.3), alpha=0.5, blend=blend)
    scenes.add_sphere(scene, glass, segments=24, rings=12)
    wall = scenes.add_plane(scene, scenes.ff_material("Wall", shade_model="SMOOTH", diffuse=(0.2, 0.3, 0.8)),
                            location=(0.0, 2.0, 0.0), size=6.0, subdivisions=2)
    wall.rotation_euler = (np.pi / 2, 0.0, 0.0)
    scenes.add_light(scene, "POINT", location=(2.0, -2.5, 1.5), name="Point", ambient=(0.1, 0.1, 0.1))
    harness.configure_exact_render(scene, 120, 90)
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.mesa_errors(scene, image, mesa_pipeline.context(120, 90))
    print(f"engine sphere {blend} two-sided={two_sided}: max {errors['max']:.2e} over {errors['interior']} px")
    assert errors["interior"] > 5000 and errors["max"] <= MESA_BOUND and errors["coverage_differs"] == 0


@pytest.mark.slow
@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_eevee_per_vertex_reads_glcolor4s_alpha_as_gl(scene, tmp_path, shade_model):
    """EEVEE's Blended method with the same per-vertex trees: glColor4's
    alpha per corner (a FLAT face its last corner's), within EEVEE's bound
    of the oracle's composite away from the planes' and (FLAT) the faces'
    edges."""
    from devtools import compare
    scenes.lit_layers(scene, "ALPHA", shade_model, colour_alpha=True, middle_blend="PREMULTIPLIED", size=SIZE)
    harness.configure_exact_render(scene, SIZE, SIZE, engine="EEVEE")
    bpy.ops.fixed_function.sync()
    passes, _seconds = harness.render_passes(scene, tmp_path / "eevee.exr")
    eevee = harness.combined(passes)
    reference, hit, ambiguous = oracle_composite(scene)
    gradient = neighbour_difference(reference)
    inner = compare.interior_mask(hit) & ~ambiguous & (gradient <= (FLAT_JUMP if shade_model == "FLAT" else 0.02))
    err = np.abs(eevee[..., :3] - reference).max(axis=-1)[inner]
    print(f"EEVEE {shade_model} glColor4 alpha: max against the oracle {err.max():.2e} over {inner.sum()} px")
    assert inner.sum() > 1000 and err.max() <= compare.BOUNDS["EEVEE"]

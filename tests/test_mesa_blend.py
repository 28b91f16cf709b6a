"""Blending (OpenGL 2.1 section 4.1.8) in Mesa's own fixed-function
pipeline (``devtools/mesa_pipeline.py``: opaque surfaces first, then the
blended ones sorted back to front with glDepthMask(GL_FALSE) and each
material's glBlendFunc), against the per-vertex oracle's composite
(``oracle.vertex.composite``: every surface along the pixel's ray back to
front, per fragment).  On layered planes that do not intersect, the two
are the same image: the four blends, glColor4's alpha (interpolated by
GL_SMOOTH, the provoking vertex's by GL_FLAT), fog with a blend, and the
alpha test with a blend."""

import bpy
import numpy as np
import pytest

from devtools import mesa_pipeline, scenes

REASON = mesa_pipeline.available()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

#: Mesa is float32; the oracle float64.
BOUND = 1e-5
SIZE = 96
BLENDS = ("ALPHA", "ADD", "MULTIPLY", "PREMULTIPLIED")


def mesa_against_the_oracle(scene, label):
    """Mesa's image against the per-vertex oracle's composite at the pixel
    centres, on Mesa's interior pixels (no face edge, silhouette or
    switch of any layer among the 8 neighbours)."""
    from devtools import engine_check, vertex_adapter
    from oracle import vertex
    bpy.context.view_layer.update()
    reference = engine_check.mesa_reference(scene, mesa_pipeline.context(SIZE, SIZE))
    vs = vertex_adapter.vertex_scene(scene)
    colour, hit, ambiguous = vertex.composite(vs.mesh, vs.camera, np.array([[0.5, 0.5]]), vs.materials,
                                              vs.shade_models, vs.lights_per_material, vs.scene)
    shape = (SIZE, SIZE)
    interior = reference["interior"] & hit.reshape(shape) & ~ambiguous.reshape(shape)
    err = np.abs(reference["mesa"][..., :3] - colour.reshape(shape + (3,))).max(axis=-1)
    coverage = int((reference["hit"] != hit.reshape(shape)).sum())
    print(f"{label}: Mesa against the oracle's composite: max {err[interior].max(initial=0):.2e} over "
          f"{int(interior.sum())} interior px (edges max {err[reference['hit'] & ~interior].max(initial=0):.1e}), "
          f"coverage differs at {coverage} px")
    return err, interior, coverage, colour.reshape(shape + (3,)), reference


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
@pytest.mark.parametrize("blend", BLENDS)
def test_mesa_blends_as_the_oracle_composites(scene, blend, shade_model):
    scenes.lit_layers(scene, blend, shade_model)
    err, interior, coverage, colour, reference = mesa_against_the_oracle(scene, f"{blend} {shade_model}")
    assert interior.sum() > (3000 if shade_model == "SMOOTH" else 1000)
    assert err[interior].max() <= BOUND and coverage == 0
    assert np.ptp(colour[interior], axis=0).max() > 0.1  # lit, layered: not one flat colour


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_mesa_blends_with_glcolor4s_alpha(scene, shade_model):
    """glColor4 per corner under GL_COLOR_MATERIAL: its alpha is the
    fragment's, interpolated (SMOOTH) or the face's last corner's (FLAT)."""
    scenes.lit_layers(scene, "ALPHA", shade_model, colour_alpha=True, middle_blend="PREMULTIPLIED")
    err, interior, coverage, _colour, _reference = mesa_against_the_oracle(scene, f"glColor4 {shade_model}")
    assert interior.sum() > (3000 if shade_model == "SMOOTH" else 1000)
    assert err[interior].max() <= BOUND and coverage == 0


def test_the_oracle_takes_the_provoking_corners_alpha_for_flat(scene):
    """The per-vertex oracle's rays carry glColor4's alpha to a FLAT
    face's fragments as the face's last corner's, on every corner of its
    triangles, where SMOOTH interpolates the corners' own (which differ
    within each face here)."""
    from devtools import vertex_adapter
    scenes.lit_layers(scene, "ALPHA", "FLAT", colour_alpha=True)
    vs = vertex_adapter.vertex_scene(scene)
    flat = vs.mesh.mesh(vs.shade_models).alphas
    smooth = vs.mesh.mesh().alphas
    front = vs.materials.index(next(m for m in vs.materials if m is not None and m.name == "Front"))
    sel = vs.mesh.material_index == front
    assert np.all(flat[sel] == vs.mesh.provoking_alpha[sel][:, None])
    assert np.abs(smooth[sel] - flat[sel]).max() > 0.04  # the corners' alphas differ within a face


@pytest.mark.parametrize("blend", ["ALPHA", "ADD"])
def test_mesa_blends_fogged_fragments(scene, blend):
    """GL fogs each fragment before it blends (fog's colour is added by Add
    once per layer)."""
    scenes.lit_layers(scene, blend)
    ff = scene.fixed_function
    ff.fog_mode, ff.fog_start, ff.fog_end, ff.fog_color = "LINEAR", 4.5, 6.5, (0.3, 0.45, 0.6)
    err, interior, coverage, _colour, _reference = mesa_against_the_oracle(scene, f"fog {blend}")
    assert interior.sum() > 3000 and err[interior].max() <= BOUND and coverage == 0


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_mesa_tests_alpha_then_blends(scene, shade_model):
    """The alpha test on glColor4's alpha (interpolated, or the face's last
    corner's) before the blend: where the front plane's alpha is under the
    reference its fragments are discarded (the middle and back planes show
    as they are), where it passes it blends; the middle plane's test on
    its material alpha passes.  No corner's alpha is at the reference."""
    front, middle = scenes.lit_layers(scene, "ALPHA", shade_model, colour_alpha=True, middle_blend="ADD")
    front.fixed_function.alpha_test, front.fixed_function.alpha_reference = "GEQUAL", 0.4
    middle.fixed_function.alpha_test, middle.fixed_function.alpha_reference = "GREATER", 0.5
    label = f"alpha test + blend {shade_model}"
    err, interior, coverage, _colour, reference = mesa_against_the_oracle(scene, label)
    assert interior.sum() > (3000 if shade_model == "SMOOTH" else 1000)
    assert err[interior].max() <= BOUND and coverage == 0
    mesa_without_test = reference["mesa"]
    front.fixed_function.alpha_test = "NONE"
    _err, _interior, _coverage, _colour, reference = mesa_against_the_oracle(scene, "no test")
    differs = np.abs(reference["mesa"] - mesa_without_test).max(axis=-1) > 1e-3
    assert 200 < differs.sum() < 0.5 * SIZE * SIZE  # the test discarded some of the front plane, not all



@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_mesa_gives_a_material_its_own_colours_after_a_tracking_one(scene, shade_model):
    """An opaque material tracking glColor drawn before one that does not:
    the second's glMaterial holds (colour tracking goes off before it; it
    took the first one's last glColor, 0.62 off the oracle)."""
    scenes.lit_layers(scene, "OPAQUE", shade_model, colour_alpha=True, middle_blend="PREMULTIPLIED")
    err, interior, coverage, _colour, _reference = mesa_against_the_oracle(scene, f"after glColor {shade_model}")
    assert interior.sum() > (3000 if shade_model == "SMOOTH" else 1000)
    assert err[interior].max() <= BOUND and coverage == 0


def test_sorted_blending_differs_where_blended_surfaces_intersect(scene):
    """What sorting cannot draw: the front plane tilted through the middle
    one (one quad each), its two triangles each partly in front and partly
    behind, sorted by their centroids.  Mesa's sorted image is then not the
    per-fragment one where the two cross; everywhere else it is."""
    import math
    scenes.lit_layers(scene, "ALPHA", subdivisions=0)
    plane = bpy.data.objects["Front"]
    plane.location, plane.rotation_euler = (0.0, 0.0, 0.5), (0.0, math.radians(25.0), 0.0)
    err, interior, _coverage, _colour, reference = mesa_against_the_oracle(scene, "intersecting")
    layers = mesa_pipeline.layers(mesa_pipeline.context(SIZE, SIZE), mesa_pipeline.mesa_scene(scene))
    both = (layers[1:] >= 0).sum(axis=0) == 2  # the front and the middle plane on the pixel
    assert err[interior & both].max() > 0.05  # drawn in the wrong order over part of the crossing
    assert err[interior & ~both].max() <= BOUND and (interior & ~both).sum() > 1000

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

from devtools import harness, mesa_pipeline, scenes

REASON = mesa_pipeline.available()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

#: Mesa is float32; the oracle float64.
BOUND = 1e-5
SIZE = 96
BLENDS = ("ALPHA", "ADD", "MULTIPLY", "PREMULTIPLIED")


def layered(scene, blend, shade_model="SMOOTH", front_alpha=0.4, middle_blend=None, colour_alpha=False,
            subdivisions=3):
    """Seen from above, lit per vertex by a point light (so the colours vary
    across each face): a front and a middle plane that blend, over an
    opaque back plane, none intersecting.  With ``colour_alpha`` the front
    plane's diffuse colour is glColor's (a corner colour attribute), whose
    alpha runs from 0.1 to 0.9 left to right and varies within each face."""
    scenes.add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), lens=50)
    common = dict(shade_model=shade_model, model="BLINN_PHONG", specular=(0.5, 0.5, 0.5), shininess=12.0)
    front = scenes.ff_material("Front", diffuse=(0.8, 0.4, 0.2), ambient=(0.2, 0.1, 0.1), emission=(0.05, 0.0, 0.0),
                               alpha=front_alpha, blend=blend,
                               color_material="AMBIENT_AND_DIFFUSE" if colour_alpha else "NONE", **common)
    middle = scenes.ff_material("Middle", diffuse=(0.1, 0.6, 0.5), ambient=(0.1, 0.2, 0.2), alpha=0.7,
                                blend=middle_blend or blend, **common)
    back = scenes.ff_material("Back", diffuse=(0.3, 0.3, 0.8), ambient=(0.1, 0.1, 0.3), **common)
    plane = scenes.add_plane(scene, front, location=(-0.4, 0.0, 1.0), size=1.6, name="Front",
                             subdivisions=subdivisions)
    scenes.add_plane(scene, middle, location=(0.4, 0.0, 0.5), size=1.6, name="Middle", subdivisions=subdivisions)
    scenes.add_plane(scene, back, location=(0.0, 0.0, 0.0), size=3.0, name="Back", subdivisions=subdivisions)
    scenes.add_light(scene, "POINT", location=(0.6, -0.8, 2.5), name="Point", ambient=(0.1, 0.1, 0.1))
    if colour_alpha:
        mesh = plane.data
        colours = mesh.color_attributes.new("Col", "FLOAT_COLOR", "CORNER")
        for loop in mesh.loops:
            x, y, _z = mesh.vertices[loop.vertex_index].co
            # the alpha differs between a face's corners: FLAT takes its last corner's
            colours.data[loop.index].color = (0.9, 0.5 + 0.2 * y, 0.3, 0.1 + 0.8 * (x + 0.8) / 1.6
                                              - 0.05 * (loop.index % 4 == 3))
        mesh.color_attributes.active_color = colours
    harness.configure_exact_render(scene, SIZE, SIZE)
    return front, middle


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
    layered(scene, blend, shade_model)
    err, interior, coverage, colour, reference = mesa_against_the_oracle(scene, f"{blend} {shade_model}")
    assert interior.sum() > (3000 if shade_model == "SMOOTH" else 1000)
    assert err[interior].max() <= BOUND and coverage == 0
    assert np.ptp(colour[interior], axis=0).max() > 0.1  # lit, layered: not one flat colour


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_mesa_blends_with_glcolor4s_alpha(scene, shade_model):
    """glColor4 per corner under GL_COLOR_MATERIAL: its alpha is the
    fragment's, interpolated (SMOOTH) or the face's last corner's (FLAT)."""
    layered(scene, "ALPHA", shade_model, colour_alpha=True, middle_blend="PREMULTIPLIED")
    err, interior, coverage, _colour, _reference = mesa_against_the_oracle(scene, f"glColor4 {shade_model}")
    assert interior.sum() > (3000 if shade_model == "SMOOTH" else 1000)
    assert err[interior].max() <= BOUND and coverage == 0


def test_the_oracle_takes_the_provoking_corners_alpha_for_flat(scene):
    """The per-vertex oracle's rays carry glColor4's alpha to a FLAT
    face's fragments as the face's last corner's, on every corner of its
    triangles, where SMOOTH interpolates the corners' own (which differ
    within each face here)."""
    from devtools import vertex_adapter
    layered(scene, "ALPHA", "FLAT", colour_alpha=True)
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
    layered(scene, blend)
    ff = scene.fixed_function
    ff.fog_mode, ff.fog_start, ff.fog_end, ff.fog_color = "LINEAR", 4.5, 6.5, (0.3, 0.45, 0.6)
    err, interior, coverage, _colour, _reference = mesa_against_the_oracle(scene, f"fog {blend}")
    assert interior.sum() > 3000 and err[interior].max() <= BOUND and coverage == 0


def test_mesa_tests_alpha_then_blends(scene):
    """The alpha test on glColor4's interpolated alpha before the blend:
    where the front plane's alpha is under the reference its fragments are
    discarded (the middle and back planes show as they are), where it
    passes it blends; the middle plane's test on its material alpha passes."""
    front, middle = layered(scene, "ALPHA", colour_alpha=True, middle_blend="ADD")
    front.fixed_function.alpha_test, front.fixed_function.alpha_reference = "GEQUAL", 0.45
    middle.fixed_function.alpha_test, middle.fixed_function.alpha_reference = "GREATER", 0.5
    err, interior, coverage, _colour, reference = mesa_against_the_oracle(scene, "alpha test + blend")
    assert interior.sum() > 3000 and err[interior].max() <= BOUND and coverage == 0
    mesa_without_test = reference["mesa"]
    front.fixed_function.alpha_test = "NONE"
    _err, _interior, _coverage, _colour, reference = mesa_against_the_oracle(scene, "no test")
    differs = np.abs(reference["mesa"] - mesa_without_test).max(axis=-1) > 1e-3
    assert 200 < differs.sum() < 0.5 * SIZE * SIZE  # the test discarded some of the front plane, not all


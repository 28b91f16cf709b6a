"""Per-vertex lighting (GL_SMOOTH, GL_FLAT) with blending and glColor4's
alpha: the fragment's alpha is glColor's, interpolated from the corners
(SMOOTH) or the face's last corner's, GL's provoking vertex (FLAT).
Cycles' per-vertex trees against the per-vertex oracle's composite
(``oracle.vertex.composite``) of non-intersecting layered planes."""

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

"""Blending (OpenGL 2.1 section 4.1.8) drawn back to front per fragment:
Alpha (SRC_ALPHA, ONE_MINUS_SRC_ALPHA), Add (ONE, ONE), Multiply
(DST_COLOR, ZERO) and Premultiplied (ONE, ONE_MINUS_SRC_ALPHA).  Cycles'
transparency against the oracle, which composites every surface along a
pixel's ray in depth order, and against GL's formula written out here."""

import bpy
import numpy as np
import pytest

from devtools import harness, scenes

TOLERANCE = 1e-4
BLENDS = ("ALPHA", "ADD", "MULTIPLY", "PREMULTIPLIED")


def gl_blend(blend, source, alpha, behind):
    """GL's blend equation with the factors, written out here."""
    source, behind = np.asarray(source, float), np.asarray(behind, float)
    return {"ALPHA": alpha * source + (1 - alpha) * behind, "ADD": source + behind,
            "MULTIPLY": source * behind, "PREMULTIPLIED": source + (1 - alpha) * behind}[blend]


def layered(scene, blend, front_alpha=0.4, middle_blend=None, size=48):
    """Seen from above: an unlit-looking (emission only) front plane and a
    middle plane that blend, over an opaque back plane: each constant, so
    every pixel has a colour GL's formula gives."""
    scenes.add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), lens=50)
    front = scenes.ff_material("Front", diffuse=(0.0, 0.0, 0.0), ambient=(0.0, 0.0, 0.0),
                               emission=(0.6, 0.3, 0.1), alpha=front_alpha, blend=blend)
    middle = scenes.ff_material("Middle", diffuse=(0.0, 0.0, 0.0), ambient=(0.0, 0.0, 0.0),
                                emission=(0.1, 0.5, 0.4), alpha=0.7, blend=middle_blend or blend)
    back = scenes.ff_material("Back", diffuse=(0.0, 0.0, 0.0), ambient=(0.0, 0.0, 0.0), emission=(0.3, 0.3, 0.8))
    scenes.add_plane(scene, front, location=(-0.4, 0.0, 1.0), size=1.6, name="Front")
    scenes.add_plane(scene, middle, location=(0.4, 0.0, 0.5), size=1.6, name="Middle")
    scenes.add_plane(scene, back, location=(0.0, 0.0, 0.0), size=3.0, name="Back")
    harness.configure_exact_render(scene, size, size)
    return front, middle


@pytest.mark.parametrize("blend", BLENDS)
def test_the_oracle_composites_as_gl(scene, blend):
    from devtools import oracle_adapter
    layered(scene, blend)
    image, coverage, _ambiguous = oracle_adapter.oracle_scene(scene).render()
    back, middle, front = (np.array(c) for c in ((0.3, 0.3, 0.8), (0.1, 0.5, 0.4), (0.6, 0.3, 0.1)))
    both = gl_blend(blend, front, 0.4, gl_blend(blend, middle, 0.7, back))
    centre = image[24, 24]  # under both planes
    assert np.abs(centre - both).max() < 1e-7, (centre, both)  # the colours are float32 properties


@pytest.mark.parametrize("osl", [False, pytest.param(True, marks=pytest.mark.slow)], ids=["svm", "osl"])
@pytest.mark.parametrize("blend", BLENDS)
def test_cycles_blends_as_gl(scene, tmp_path, blend, osl):
    from devtools import compare, oracle_adapter
    layered(scene, blend)
    scene.cycles.shading_system = osl
    bpy.ops.fixed_function.sync()
    assert any(n.bl_idname == "ShaderNodeScript" for n in bpy.data.materials["Front"].node_tree.nodes) == osl
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    image = harness.combined(passes)
    ref, coverage, ambiguous = oracle_adapter.oracle_scene(scene).render()
    interior = compare.interior_mask(coverage == 1) & ~ambiguous
    err = np.abs(image[..., :3] - ref).max(axis=-1)
    # away from the planes' edges, where the pixel centre may fall either side
    print(f"cycles {blend} osl={osl}: max {err[interior].max():.2e} over {int(interior.sum())} px, "
          f"all {err.max():.2e}")
    assert np.isfinite(image).all() and interior.sum() > 1000
    assert err[interior].max() <= TOLERANCE


def test_an_opaque_material_gets_no_node_more(scene):
    from bl_ext.user_default.fixed_function.nodes import tags
    front, _middle = layered(scene, "OPAQUE")
    bpy.ops.fixed_function.sync()
    count = len(tags.generated_nodes(front.node_tree))
    for blend, more in (("ALPHA", 3), ("ADD", 2), ("PREMULTIPLIED", 4), ("MULTIPLY", 0), ("OPAQUE", 0)):
        front.fixed_function.blend = blend
        bpy.ops.fixed_function.sync()
        assert len(tags.generated_nodes(front.node_tree)) == count + more, blend  # as the settings page says


@pytest.mark.slow
@pytest.mark.parametrize("blend", BLENDS)
def test_eevee_blends_as_cycles(scene, tmp_path, blend):
    """EEVEE's Blended method (sorted per object: the planes do not
    intersect) with the same closures: within EEVEE's bound of Cycles; the
    artist's render method is back when the lighting is turned off."""
    from devtools.compare import BOUNDS, interior_mask
    front, _middle = layered(scene, blend)
    bpy.ops.fixed_function.sync()
    assert front.surface_render_method == "BLENDED"
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    cycles = harness.combined(passes)
    harness.configure_exact_render(scene, 48, 48, engine="EEVEE")
    passes, _seconds = harness.render_passes(scene, tmp_path / "eevee.exr")
    eevee = harness.combined(passes)
    inner = interior_mask(cycles[..., 3] > 0.5)
    err = np.abs(eevee[..., :3] - cycles[..., :3]).max(axis=-1)[inner]
    print(f"EEVEE {blend}: max against Cycles {err.max():.2e} over {inner.sum()} px")
    assert inner.sum() > 1000 and err.max() <= BOUNDS["EEVEE"] + BOUNDS["CYCLES"]
    front.fixed_function.enabled = False
    bpy.ops.fixed_function.sync()
    assert front.surface_render_method == "DITHERED"

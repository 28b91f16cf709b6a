"""Blending in the render engine (OpenGL 2.1 section 4.1.8), drawn back to
front per fragment by depth peeling: the engine's image against the
oracle's composite (every surface along the pixel's ray in depth order,
down to the first opaque one), which Cycles' transparency matches
(``test_blend.py``)."""

import numpy as np
import pytest

from devtools import compare, engine_check, harness, oracle_adapter, scenes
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

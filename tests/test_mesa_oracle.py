"""The NumPy oracle against Mesa's own fixed-function lighting (OpenGL 2.1
via OSMesa): random materials, lights of every kind, attenuation, spots,
local viewer, at random points and normals in eye space.  This checks the
oracle's reading of the GL equations against a real GL implementation."""

import numpy as np
import pytest

from devtools import mesa_gl
from devtools.mesa_gl import TOLERANCE, random_case

REASON = mesa_gl.available()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

@pytest.mark.parametrize("seed", range(12))
def test_oracle_matches_mesa(ff, seed):
    import oracle
    material, scene, lights, points, normals = random_case(seed)
    mesa = mesa_gl.lit_colours(points, normals, material, lights, scene)
    ours = oracle.shade(points, normals, np.zeros(len(points), bool), material, lights, scene, np.eye(4))
    use = ~ours.ambiguous
    err = np.abs(mesa - ours.colour).max(axis=1)
    print(f"seed {seed}: {len(lights)} lights, local viewer {scene.local_viewer}, max |Mesa - oracle| "
          f"{err[use].max():.2e} over {use.sum()} points")
    assert use.sum() > 350 and (mesa.max() > 0.1)
    assert err[use].max() <= TOLERANCE


def test_shininess_zero_differs_from_mesa_for_positional_lights(ff):
    """The contract here is GL's formula with 0^0 = 1 (spec = 1 wherever
    n.l > 0).  Mesa agrees for directional lights but gives less specular
    for positional ones at shininess 0: a known, measured divergence."""
    import dataclasses
    import oracle
    material, scene, lights, points, normals = random_case(8)
    material = dataclasses.replace(material, shininess=0.0)
    errors = {}
    for light in lights:
        mesa = mesa_gl.lit_colours(points, normals, material, [light], scene)
        ours = oracle.shade(points, normals, np.zeros(len(points), bool), material, [light], scene, np.eye(4))
        errors[light.kind] = float(np.abs(mesa - ours.colour).max(axis=1)[~ours.ambiguous].max())
    print("shininess 0, max |Mesa - oracle|:", {k: f"{v:.1e}" for k, v in errors.items()})
    assert errors["DIRECTIONAL"] <= TOLERANCE
    assert errors["POINT"] > TOLERANCE and errors["SPOT"] > TOLERANCE  # if Mesa changes, revisit this

"""The NumPy oracle against Mesa's own fixed-function lighting (OpenGL 2.1
via OSMesa): random materials, lights of every kind, attenuation, spots,
local viewer, at random points and normals in eye space.  This checks the
oracle's reading of the GL equations against a real GL implementation."""

import math

import numpy as np
import pytest

import mesa_gl

REASON = mesa_gl.available()
pytestmark = pytest.mark.skipif(REASON is not None, reason=REASON or "")

# Mesa evaluates in float32 (llvmpipe), with its own pow.
TOLERANCE = 2e-4


def _light(rng, kind):
    from bl_ext.user_default.fixed_function.core.lighting import LightParams
    axis = rng.normal(0, 1, 3)
    axis /= np.linalg.norm(axis)
    helper = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    helper /= np.linalg.norm(helper)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2] = helper, np.cross(axis, helper), axis
    m[:3, 3] = rng.uniform(-1.5, 1.5, 3)
    if kind == "SPOT":  # aim roughly at the points
        to_centre = -m[:3, 3] / np.linalg.norm(m[:3, 3])
        m[:3, 2] = -to_centre
    colour = lambda: tuple(rng.uniform(0, 1, 3))
    return LightParams(f"l{kind}", kind=kind, ambient=colour() if rng.random() < 0.5 else (0, 0, 0),
                       diffuse=colour(), specular=colour(), constant_attenuation=rng.uniform(0.2, 1.5),
                       linear_attenuation=rng.uniform(0, 1), quadratic_attenuation=rng.uniform(0, 1),
                       spot_cutoff=math.radians(rng.uniform(10, 90)), spot_exponent=rng.uniform(0, 64),
                       matrix=tuple(map(tuple, m)))


def _case(seed, shininess_choices=(1.0, 8.0, 40.0, 128.0)):
    from bl_ext.user_default.fixed_function.core.lighting import MaterialParams, SceneParams
    rng = np.random.default_rng(seed)
    material = MaterialParams("m", model="BLINN_PHONG", ambient=tuple(rng.uniform(0, 0.5, 3)),  # GL's own model
                              diffuse=tuple(rng.uniform(0, 1, 3)), specular=tuple(rng.uniform(0, 1, 3)),
                              emission=tuple(rng.uniform(0, 0.2, 3)), shininess=float(rng.choice(shininess_choices)))
    scene = SceneParams(global_ambient=tuple(rng.uniform(0, 0.3, 3)), local_viewer=bool(seed % 2),
                        two_sided=False, clamp=True)
    lights = [_light(rng, kind) for kind in ("DIRECTIONAL", "POINT", "SPOT")[: 1 + seed % 3]]
    points = rng.uniform(-0.6, 0.6, (400, 3))
    normals = rng.normal(0, 1, (400, 3))
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return material, scene, lights, points, normals


@pytest.mark.parametrize("seed", range(12))
def test_oracle_matches_mesa(ff, seed):
    import oracle
    material, scene, lights, points, normals = _case(seed)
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
    material, scene, lights, points, normals = _case(8)
    material = dataclasses.replace(material, shininess=0.0)
    errors = {}
    for light in lights:
        mesa = mesa_gl.lit_colours(points, normals, material, [light], scene)
        ours = oracle.shade(points, normals, np.zeros(len(points), bool), material, [light], scene, np.eye(4))
        errors[light.kind] = float(np.abs(mesa - ours.colour).max(axis=1)[~ours.ambiguous].max())
    print("shininess 0, max |Mesa - oracle|:", {k: f"{v:.1e}" for k, v in errors.items()})
    assert errors["DIRECTIONAL"] <= TOLERANCE
    assert errors["POINT"] > TOLERANCE and errors["SPOT"] > TOLERANCE  # if Mesa changes, revisit this

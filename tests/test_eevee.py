"""EEVEE (through Mesa's software OpenGL here) renders the same lighting
trees.  Its film is half float, so the comparison reads the position and
normal to finer digits (compare.FINE), counts pixels the film cannot place
on one side of a switch (n.l = 0, a spot's cone) as measurement, and
reports silhouettes apart."""

import pytest

from devtools import harness
from devtools.compare import BAND_LIMIT, BOUNDS

from devtools.scenes import lit_sphere_scene as build

# The colour is stored to 11 significant bits (llvmpipe truncates): up to
# 1e-3 at 1.0; twice that is left for the renderer.
EEVEE_TOLERANCE = BOUNDS["EEVEE"]
# Ray-cast: EEVEE's one sample is at the pixel centre, as the oracle's ray is,
# so only the colour's rounding is left here too, with High Quality Normals.
EEVEE_RAY_TOLERANCE = BOUNDS["EEVEE_RAY"]


def eevee_scene(scene, high_quality_normals=True, shininess=None):
    mat = build(scene, "BLINN_PHONG", ("POINT", "SPOT"))
    if shininess is not None:
        mat.fixed_function.shininess = shininess
    harness.configure_exact_render(scene, 40, 40, engine="EEVEE")  # turns High Quality Normals on
    # EEVEE packs vertex normals into 10 bits unless told otherwise: a 2e-3
    # error in the normal, 1e-2 in a sharp highlight.
    scene.render.use_high_quality_normals = high_quality_normals


@pytest.mark.slow
def test_eevee_matches_oracle(scene, compare):
    eevee_scene(scene)
    result = compare(scene)
    print(f"EEVEE ({result['film_bits']}-bit film): renderer {result['aov_interior_max']:.2e}, "
          f"silhouette {result['aov_silhouette_max']:.2e} ({result['aov_silhouette_pixels']} px), "
          f"band {result['aov_band_pixels']} px max {result['aov_band_max']:.2e}; position known to "
          f"{result['position_error_max']:.1e}, normal to {result['normal_error_max']:.1e}; "
          f"ray interior {result['ray_interior_max']:.2e}, silhouette {result['ray_silhouette_max']:.2e}, "
          f"{result['seconds']:.1f} s")
    assert result["film_bits"] == 11  # the measures below are sized for a half-float film
    assert result["covered"] > 400 and result["aov_interior_pixels"] > 200
    assert result["aov_interior_max"] <= EEVEE_TOLERANCE
    assert result["aov_silhouette_max"] <= EEVEE_TOLERANCE  # one sample: no mix of two surfaces
    assert result["aov_band_fraction"] <= BAND_LIMIT
    # The fine digits are read: the position alone would be known to only
    # |p| * 2^-10, up to 5e-3 here.
    assert result["position_error_max"] < 2e-4 and result["normal_error_max"] < 1e-4
    assert result["ray_interior_max"] <= EEVEE_RAY_TOLERANCE


@pytest.mark.slow
def test_eevee_packed_normals_show_in_the_ray_cast(compare):
    """The ray-cast measure sees EEVEE's default 10-bit normals in a sharp
    highlight (the AOVs cannot: they carry the same normal); High Quality
    Normals, which the comparisons ask for, remove the difference."""
    errors = {}
    for high_quality in (False, True):
        scene = harness.new_scene()
        eevee_scene(scene, high_quality_normals=high_quality, shininess=100.0)
        result = compare(scene)
        errors[high_quality] = result["ray_interior_max"]
        assert result["aov_interior_max"] <= EEVEE_TOLERANCE
    print(f"EEVEE ray interior, n = 100: packed normals {errors[False]:.2e}, high quality {errors[True]:.2e}")
    assert errors[True] <= EEVEE_RAY_TOLERANCE < errors[False]

"""EEVEE (through Mesa's software OpenGL here) renders the same lighting
trees; its film is half float, so the tolerance is half-float sized."""

import pytest

from devtools import harness

from test_scenes import build

EEVEE_TOLERANCE = 2e-3  # at the render's own points: half-float film, 11 significant bits
EEVEE_RAY_TOLERANCE = 5e-3  # ray-cast: EEVEE's one sample is not exactly at the pixel centre


@pytest.mark.slow
def test_eevee_matches_oracle(scene, compare):
    build(scene, "BLINN_PHONG", ("POINT", "SPOT"))
    harness.configure_exact_render(scene, 40, 40, engine="EEVEE")
    result = compare(scene)
    print(f"EEVEE: aov max {result['aov_max']:.2e}, interior {result['ray_interior_max']:.2e}, "
          f"silhouette {result['ray_silhouette_max']:.2e}, {result['seconds']:.1f} s")
    assert result["covered"] > 400
    assert result["aov_max"] <= EEVEE_TOLERANCE
    assert result["ray_interior_max"] <= EEVEE_RAY_TOLERANCE

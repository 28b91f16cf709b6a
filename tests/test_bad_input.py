"""Bad or extreme input gives a finite render that still matches the oracle,
or a clear error; never NaN, a crash or a lost tree."""

import math

import bpy
import numpy as np
import pytest

from devtools import harness, scenes
from devtools.compare import BOUNDS


def _scene(scene, **material):
    scenes.add_camera(scene, location=(0.0, -5.0, 0.0))
    mat = scenes.ff_material("M", **{"specular": (1.0, 1.0, 1.0), "shininess": 20.0, **material})
    plane = scenes.add_plane(scene, mat, size=3.0, subdivisions=3)
    plane.rotation_euler = (math.pi / 2, 0.0, 0.0)  # faces the camera (normal -Y)
    harness.configure_exact_render(scene, 24, 24)
    return mat


def _check(result):
    assert np.isfinite(result["image"]).all()
    assert result["aov_max"] <= BOUNDS["CYCLES"], result["aov_max"]
    assert result["ambiguous"] < result["covered"]


def test_light_exactly_on_the_surface(scene, compare):
    """Every n.l is ~0 here (the light lies in the plane); with no specular
    term nothing switches, so every pixel must match."""
    _scene(scene, specular=(0.0, 0.0, 0.0))
    scenes.add_light(scene, "POINT", location=(0.0, 0.0, 0.0), constant_attenuation=0.0,
                     quadratic_attenuation=1.0, ambient=(0.2, 0.2, 0.2))
    result = compare(scene, raycast=False)
    assert np.isfinite(result["image"]).all()
    assert result["aov_max_all"] <= BOUNDS["CYCLES"]


def test_attenuation_all_zero(scene, compare):
    _scene(scene)
    scenes.add_light(scene, "POINT", location=(0.5, -1.0, 0.5), constant_attenuation=0.0)
    result = compare(scene, raycast=False)
    _check(result)
    assert result["image"][..., :3].max() == pytest.approx(1.0)  # 1/floor, clamped


@pytest.mark.parametrize("shininess", [0.0, 20.0])
def test_zero_half_vector(scene, compare, shininess):
    """l = -v: a sun behind the surface, seen through a back face lit with
    its front normal (one-sided lighting), so n.l > 0 and l + v = 0."""
    _scene(scene, shininess=shininess)
    plane = scene.objects["Plane"]
    plane.rotation_euler = (-math.pi / 2, 0.0, 0.0)  # back face to the camera
    sun = scenes.add_light(scene, "SUN", location=(0.0, 5.0, 0.0), target=(0.0, 0.0, 0.0))
    sun.rotation_euler = (-math.pi / 2, 0.0, 0.0)  # +Z axis = +Y: l = (0, 1, 0) = -v
    _check(compare(scene, raycast=False))


def test_grazing_light(scene, compare):
    _scene(scene)
    sun = scenes.add_light(scene, "SUN")
    sun.rotation_euler = (math.pi / 2 + 1e-7, 0.0, math.pi / 2)  # axis within 1e-7 of the plane
    result = compare(scene, raycast=False)
    assert np.isfinite(result["image"]).all()


@pytest.mark.parametrize("shininess", [0.0, 1e-6, 128.0, 10_000.0])
def test_extreme_shininess(scene, compare, shininess):
    _scene(scene, shininess=shininess)
    scenes.add_light(scene, "POINT", location=(0.2, -2.0, 0.1))
    _check(compare(scene, raycast=False))


@pytest.mark.parametrize("size, exponent", [(math.radians(1), 128.0), (math.pi, 0.0), (math.pi, 128.0)])
def test_extreme_spots(scene, compare, size, exponent):
    _scene(scene)
    scenes.add_light(scene, "SPOT", location=(0.0, -1.0, 0.0), spot_size=size, spot_exponent=exponent)
    _check(compare(scene, raycast=False))


def test_no_camera_and_no_lights(scene, render):
    mat = _scene(scene)
    assert bpy.ops.fixed_function.sync() == {"FINISHED"}  # no lights: base term only
    assert "FF Emission" in mat.node_tree.nodes
    scene.camera = None
    bpy.data.objects.remove(bpy.data.objects["Camera"])
    assert bpy.ops.fixed_function.sync() == {"FINISHED"}
    from devtools import oracle_adapter
    with pytest.raises(ValueError, match="no camera"):
        oracle_adapter.oracle_scene(scene)


def test_non_finite_values_are_replaced(scene, compare):
    mat = _scene(scene)
    light = scenes.add_light(scene, "POINT", location=(0.5, -2.0, 0.5))
    for owner, name in ((mat.fixed_function, "shininess"), (light.data.fixed_function, "linear_attenuation")):
        for bad in (float("nan"), float("inf"), -1.0, 1e30):
            setattr(owner, name, bad)
            assert bpy.ops.fixed_function.sync() == {"FINISHED"}
            result = compare(scene, raycast=False)
            assert np.isfinite(result["image"]).all(), (name, bad)
    mat.fixed_function.diffuse = (float("nan"), -3.0, 1e30)
    result = compare(scene, raycast=False)
    assert np.isfinite(result["image"]).all() and result["aov_max"] <= BOUNDS["CYCLES"]


def test_unlit_pixels_stay_opaque(scene, render):
    _scene(scene, ambient=(0.0, 0.0, 0.0), specular=(0.0, 0.0, 0.0))
    bpy.ops.fixed_function.sync()
    image = harness.combined(render(scene)[0])
    covered = image[..., 3] > 0
    assert covered.sum() > 100
    assert np.all(image[covered][:, :3] == 0.0) and np.all(image[covered][:, 3] == 1.0)

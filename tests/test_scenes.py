"""Whole scenes rendered by Cycles through the installed add-on, against the
float64 oracle: at the render's own shading points (AOVs) and by the
oracle's own ray casting."""

import math

import pytest

from devtools import scenes
from devtools.compare import BOUNDS
from devtools.scenes import LIGHT_SETUPS
from devtools.scenes import lit_sphere_scene as build


def check(result, min_covered=400):
    assert result["covered"] > min_covered
    assert result["ambiguous"] < 0.05 * result["covered"]
    assert result["aov_max"] <= BOUNDS["CYCLES"], result["aov_max"]
    assert result["interior_pixels"] > min_covered // 2
    assert result["ray_interior_max"] <= BOUNDS["RAY_INTERIOR"], result["ray_interior_max"]


@pytest.mark.parametrize("light", sorted(LIGHT_SETUPS))
@pytest.mark.parametrize("model", ["LAMBERT", "PHONG", "BLINN_PHONG"])
def test_model_and_light_kind(scene, compare, model, light):
    build(scene, model, (light,))
    result = compare(scene)
    print(f"{model} {light}: aov max {result['aov_max']:.2e}, interior {result['ray_interior_max']:.2e}, "
          f"silhouette {result['ray_silhouette_max']:.2e}")
    check(result)


@pytest.mark.parametrize("flags", [
    dict(local_viewer=True),
    dict(two_sided=True),
    dict(clamp=False),
    dict(global_ambient=(0.0, 0.0, 0.0)),
    dict(local_viewer=True, two_sided=True, clamp=False),
], ids=lambda f: "+".join(f))
def test_scene_flags(scene, compare, flags):
    build(scene, "BLINN_PHONG", ("POINT", "SUN"), **flags)
    check(compare(scene))


def test_flags_change_the_image(scene, compare):
    """The flags are not ignored: each one changes pixels the oracle predicts."""
    build(scene, "PHONG", ("POINT",))
    base = compare(scene, raycast=False)["image"]
    for flag, value in (("local_viewer", True), ("two_sided", True)):
        setattr(scene.fixed_function, flag, value)
        changed = compare(scene, raycast=False)
        assert abs(changed["image"] - base).max() > 0.05, flag
        setattr(scene.fixed_function, flag, not value)


def test_camera_space_headlight(scene, compare):
    mat = build(scene, "BLINN_PHONG", ())
    headlight = scenes.add_light(scene, "POINT", location=(0.0, 0.0, 0.0), name="Headlight",
                                 space="CAMERA")
    headlight.rotation_euler = (0.0, 0.0, 0.0)
    spot = scenes.add_light(scene, "SPOT", location=(0.3, 0.2, 0.0), name="Head spot", space="CAMERA",
                            spot_size=math.radians(30), spot_exponent=2.0)
    spot.rotation_euler = (0.0, 0.0, 0.0)
    assert mat.fixed_function.enabled
    check(compare(scene))


def test_several_lights_and_light_colour(scene, compare):
    build(scene, "BLINN_PHONG", ("SUN", "POINT", "SPOT", "AREA"))
    scene.objects["POINT light"].data.color = (1.0, 0.2, 0.2)
    scene.objects["SUN light"].data.fixed_function.specular = (0.0, 0.5, 1.0)
    check(compare(scene))


def test_non_uniform_scale(scene, compare):
    build(scene, "PHONG", ("POINT",), back_plane=False)
    sphere = scene.objects["Sphere"]
    sphere.scale = (1.6, 0.5, 0.8)
    sphere.rotation_euler = (0.3, 0.2, 0.5)
    check(compare(scene), min_covered=150)


def test_hidden_light_is_left_out(scene, compare):
    build(scene, "LAMBERT", ("POINT", "SUN"))
    scene.objects["SUN light"].hide_render = True
    result = compare(scene)
    check(result)
    mat = scene.objects["Sphere"].material_slots[0].material
    assert not any("L1" in n.name for n in mat.node_tree.nodes)


def test_the_oracle_ray_cast_in_chunks_finds_the_same_hits(scene, monkeypatch):
    """The oracle intersects a tile's rays with its triangles a chunk at a
    time (a file of 1,900 teapots needed 22 GB at once): tiny chunks give
    the nearest hits one pass over every triangle gives."""
    import numpy as np

    import oracle
    from devtools import oracle_adapter
    build(scene, "BLINN_PHONG", ("POINT",))
    scenes.add_sphere(scene, scenes.ff_material("Behind"), location=(0.3, 1.5, 0.2), segments=24, rings=12)
    reference = oracle_adapter.oracle_scene(scene)
    offsets = np.array([[0.5, 0.5], [0.25, 0.75]])
    monkeypatch.setattr(oracle, "CHUNK", 10 ** 9)
    whole = oracle.cast_camera_rays(reference.mesh, reference.camera, offsets)
    monkeypatch.setattr(oracle, "CHUNK", 7)
    chunked = oracle.cast_camera_rays(reference.mesh, reference.camera, offsets)
    assert whole.hit.sum() > 500 and np.array_equal(whole.hit, chunked.hit)
    assert np.array_equal(whole.triangle, chunked.triangle) and np.array_equal(whole.position, chunked.position)

"""Light culling: a light is left out of an object's materials only when its
contribution cannot reach the threshold, and the render's error against the
oracle with every light stays under the threshold on every pixel."""

import math

import bpy
import numpy as np

from devtools import harness, scenes
from devtools.compare import BOUNDS


def _lights(mat):
    from bl_ext.user_default.fixed_function.nodes.material import light_node_count
    return light_node_count(mat)


def test_bound_holds_at_random_points(ff):
    import oracle
    from core.culling import PlacedLight, contribution_bound
    from core.lighting import LightParams, MaterialParams, SceneParams
    rng = np.random.default_rng(3)
    material = MaterialParams("m", ambient=(0.3, 0.2, 0.1), diffuse=(0.9, 0.5, 0.2), specular=(1, 1, 1),
                              shininess=5.0)
    scene = SceneParams(global_ambient=(0, 0, 0), clamp=False)
    for _ in range(300):
        kind = rng.choice(["POINT", "SPOT"])
        pos = rng.normal(0, 6, 3)
        axis = rng.normal(0, 1, 3)
        axis /= np.linalg.norm(axis)
        frame = np.eye(4)
        frame[:3, 2] = axis
        frame[:3, 3] = pos
        light = LightParams("l", kind=kind, ambient=(0.2, 0.2, 0.2), constant_attenuation=rng.uniform(0, 2),
                            linear_attenuation=rng.uniform(0, 1), quadratic_attenuation=rng.uniform(0, 1),
                            spot_cutoff=rng.uniform(0.05, math.pi / 2), spot_exponent=rng.uniform(0, 20),
                            matrix=tuple(map(tuple, frame)))
        centre, radius = rng.normal(0, 4, 3), rng.uniform(0.1, 2.0)
        bound = contribution_bound(material, PlacedLight(light, np.eye(4)), centre, radius)
        points = centre + rng.normal(0, 1, (200, 3)) * radius / 2.0
        points = points[np.linalg.norm(points - centre, axis=1) <= radius]
        normals = oracle.normalize(pos - points)  # the brightest orientation: facing the light
        shaded = oracle.shade(points, normals, np.zeros(len(points), bool), material, [light], scene, np.eye(4))
        assert shaded.colour.max() <= bound + 1e-12


def _far_lights_scene(scene, count=64, threshold=1.0 / 512.0):
    scene.fixed_function.cull_threshold = threshold
    scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    mat = scenes.ff_material("M", specular=(1, 1, 1), shininess=16.0)
    scenes.add_sphere(scene, mat, segments=24, rings=12)
    rng = np.random.default_rng(5)
    for i in range(count):
        direction = rng.normal(0, 1, 3)
        direction /= np.linalg.norm(direction)
        scenes.add_light(scene, "POINT", location=tuple(direction * rng.uniform(2.0, 40.0)), name=f"L{i:02d}",
                         quadratic_attenuation=1.0, constant_attenuation=0.2)
    harness.configure_exact_render(scene, 40, 40)
    return mat


def test_culling_keeps_error_under_the_threshold(scene, compare):
    mat = _far_lights_scene(scene)
    result = compare(scene, raycast=False)  # the oracle uses every light
    kept = _lights(mat)
    assert 0 < kept < 64
    print(f"culling kept {kept} of 64 lights, max error {result['aov_max']:.2e} (threshold {1/512:.2e})")
    assert result["aov_max_all"] < 1.0 / 512.0


def test_threshold_zero_keeps_every_light(scene, compare):
    mat = _far_lights_scene(scene, count=16, threshold=0.0)
    result = compare(scene, raycast=False)
    assert _lights(mat) == 16
    assert result["aov_max"] <= BOUNDS["CYCLES"]


def test_shared_material_gets_the_union_of_its_objects_lights(scene):
    scene.fixed_function.cull_threshold = 1.0 / 512.0
    scenes.add_camera(scene, location=(0.0, -30.0, 0.0))
    mat = scenes.ff_material("Shared")
    scenes.add_sphere(scene, mat, location=(-10.0, 0.0, 0.0), name="Left", segments=8, rings=4)
    scenes.add_sphere(scene, mat, location=(10.0, 0.0, 0.0), name="Right", segments=8, rings=4)
    for name, x in (("Near left", -10.0), ("Near right", 10.0)):
        scenes.add_light(scene, "POINT", location=(x, -2.0, 0.0), name=name, quadratic_attenuation=4.0,
                         constant_attenuation=0.0)
    bpy.ops.fixed_function.sync()
    assert _lights(mat) == 2
    bpy.data.objects.remove(scene.objects["Right"])
    bpy.ops.fixed_function.sync()
    assert _lights(mat) == 1


def test_spot_cone_pointing_away_is_culled(scene):
    mat = scenes.ff_material("M")
    _sphere, spot = scenes.sphere_scene(scene, mat, "SPOT", size=None, segments=8, rings=4, location=(0.0, -4.0, 0.0),
                                        target=(0.0, -8.0, 0.0), spot_size=math.radians(30))
    bpy.ops.fixed_function.sync()
    assert _lights(mat) == 0
    scenes.look_at(spot, (0.0, -4.0, 0.0), (0.0, 0.0, 0.0))
    bpy.ops.fixed_function.sync()
    assert _lights(mat) > 0


def test_culling_sees_lights_moved_by_a_script_just_before_sync(scene, compare):
    """Setting location does not update matrix_world until the depsgraph
    runs; a sync right after must still cull from where the light is."""
    mat = scenes.ff_material("M")
    _sphere, lamp = scenes.sphere_scene(scene, mat, "SPOT", location=(0.0, -3.0, 0.0), target=(0.0, 0.0, 0.0),
                                        spot_size=math.radians(40))
    bpy.ops.fixed_function.sync()
    assert _lights(mat) > 0
    scenes.look_at(lamp, (0.0, -3.0, 0.0), (0.0, -9.0, 0.0))  # now aims away: no depsgraph run since
    lamp.data.fixed_function.spot_exponent = 1.0  # its update callback syncs at once
    assert _lights(mat) == 0
    scenes.look_at(lamp, (0.0, -3.0, 0.0), (0.0, 0.0, 0.0))
    result = compare(scene, raycast=False)  # aimed back: kept, and right
    assert _lights(mat) > 0 and result["aov_max"] <= BOUNDS["CYCLES"]

"""Moving a light or the camera changes the render correctly with no sync."""

import math

import bpy
import numpy as np
import pytest

from devtools import harness, scenes
from devtools.compare import BOUNDS


def test_moving_light_and_camera_needs_no_sync(scene, compare, no_auto_sync):
    cam = scenes.add_camera(scene, location=(0.0, -6.0, 0.5))
    mat = scenes.ff_material("M", specular=(1, 1, 1), shininess=30.0, diffuse=(0.7, 0.4, 0.2))
    scenes.add_sphere(scene, mat, segments=24, rings=12)
    spot = scenes.add_light(scene, "SPOT", location=(2.0, -3.0, 2.0), spot_size=math.radians(40), spot_exponent=4)
    sun = scenes.add_light(scene, "SUN", location=(-3.0, -1.0, 1.0))
    head = scenes.add_light(scene, "POINT", name="Head", space="CAMERA", location=(0.0, 0.5, 0.0))
    harness.configure_exact_render(scene, 40, 40)
    before = compare(scene, raycast=False)
    assert before["aov_max"] <= BOUNDS["CYCLES"]
    nodes_before = [n.name for n in mat.node_tree.nodes]

    scenes.look_at(spot, (-2.0, -3.0, 1.0), (0.3, 0.0, 0.0))
    scenes.look_at(sun, (1.0, -1.0, 4.0), (0.0, 0.0, 0.0))
    scenes.look_at(cam, (3.0, -5.0, 1.5), (0.0, 0.0, 0.0))
    head.location = (0.4, 0.0, 0.0)
    from devtools.compare import add_geometry_aovs, aov_surface, render_with_points
    from devtools import oracle_adapter
    import oracle
    add_geometry_aovs(scene)  # adds AOV nodes only; no sync runs (with OSL: after the render, for its points)
    passes, image, _ = render_with_points(scene, harness.Path(bpy.app.tempdir or "/tmp") / "drivers_after.exr")
    image = image[..., :3].reshape(-1, 3)
    ref = oracle_adapter.oracle_scene(scene)
    surface = aov_surface(passes, oracle)
    shaded = oracle.shade_surface(surface, ref.materials, ref.lights_per_material, ref.scene, ref.camera.matrix)
    use = surface.hit & ~shaded.ambiguous
    assert np.abs(image - shaded.colour).max(axis=-1)[use].max() <= BOUNDS["CYCLES"]
    assert np.abs(image.reshape(before["image"][..., :3].shape) - before["image"][..., :3]).max() > 0.1
    assert [n.name for n in mat.node_tree.nodes if not n.name.startswith("AOV")] == \
        [n for n in nodes_before if not n.startswith("AOV")]


def test_drivers_use_no_python_expressions(scene):
    scenes.sphere_scene(scene, scenes.ff_material("M"), "SPOT", size=None, segments=8, rings=4)
    bpy.ops.fixed_function.sync()
    drivers = [fc.driver for tree in bpy.data.node_groups if tree.animation_data
               for fc in tree.animation_data.drivers]
    assert drivers and all(d.type == "AVERAGE" and len(d.variables) == 1 and d.is_valid for d in drivers)


@pytest.mark.parametrize("x", [1.5e-5, 7e-6, 0.5, 2.0, -1.5e-5, 1e5 + 0.123])
def test_driven_light_position_is_exact(scene, x):
    """Driver curves carry no keys, so the light's float32 position reaches
    the tree unchanged (a keyed curve zeroed +1.5e-5 and rounded 0.5 down)."""
    _sphere, light = scenes.sphere_scene(scene, scenes.ff_material("M"), size=None, segments=8, rings=4,
                                         location=(x, -x, 2 * x))
    bpy.ops.fixed_function.sync()
    bpy.context.evaluated_depsgraph_get().update()
    group = bpy.data.materials["M"].node_tree.nodes["FF L0"].node_tree
    node = group.nodes["matrix col 3"]
    assert tuple(node.inputs[i].default_value for i in range(3)) == tuple(light.matrix_world.translation)


def test_keyframed_colour_of_a_light_without_diffuse_rays_stays_dark(animation_errors):
    """Blender's startup scene, the material's diffuse and ambient colours
    keyframed, the light's diffuse ray visibility off: a driven product
    still has the visibility's factor, so the light adds no diffuse term
    on any frame (its driver once multiplied the colours alone and lit it).
    No culling: it would leave the light out, its products being zero."""
    from devtools.scenes import startup
    scene = startup()
    scene.fixed_function.cull_threshold = 0.0
    material = bpy.data.materials["Material"]
    ff = material.fixed_function
    ff.enabled = True
    for frame, (diffuse, ambient) in ((1, ((0.9, 0.2, 0.1), (0.2, 0.2, 0.2))), (3, ((0.1, 0.8, 0.3), (0.6, 0.5, 0.1)))):
        ff.diffuse, ff.ambient = diffuse, ambient
        ff.keyframe_insert("diffuse", frame=frame)
        ff.keyframe_insert("ambient", frame=frame)
    bpy.data.objects["Light"].visible_diffuse = False
    scene.frame_start, scene.frame_end = 1, 3
    scene.frame_set(1)
    bpy.ops.fixed_function.sync()
    errors, images = animation_errors(scene)
    assert max(errors) <= 1e-4, errors
    assert np.abs(images[0] - images[2]).max() > 0.05

"""The Fixed Function render engine against its references: PIXEL against
the float64 oracle at the pixel centres (within 1e-4), SMOOTH and FLAT
against Mesa's own fixed-function pipeline drawing the same faces with the
same state (within 1e-5 in a float framebuffer, edge pixels counted
apart), on the course's figures, Blender's startup scene and real-scene
rules; and what it keeps across frames."""

from __future__ import annotations

import math

import bpy
import mathutils
import numpy as np
import pytest

from bl_ext.user_default.fixed_function.addon import compat
from devtools import engine_check, harness, mesa_pipeline, scenes
from devtools.compare import BOUNDS

PIXEL_BOUND = BOUNDS["FIXED_FUNCTION"]
MESA_BOUND = BOUNDS["MESA"]

REASON = mesa_pipeline.available()


def _report():
    from bl_ext.user_default.fixed_function.addon.engine import report
    return report.last_report


def _examples():
    import sys
    sys.path.insert(0, str(harness.ROOT / "examples"))
    import scenes as examples
    return examples


def _figure(name, size=96, **params):
    scene = harness.new_scene()
    scene.render.resolution_x = scene.render.resolution_y = size
    _examples().SCENES[name](scene, **params)
    harness.configure_exact_render(scene, scene.render.resolution_x, scene.render.resolution_y)
    return scene


PIXEL_FIGURES = {
    "example (sun, attenuated spot, camera headlight)": ("example", {}),
    "phong grid (orthographic, Phong)": ("phong_grid", {}),
    "glColor: colour attribute and object colour": ("vertex_colours", {}),
    "placement, camera-space light": ("placement", {"space": "CAMERA", "step": 2}),
    "spotlights": ("spotlights", {"cutoff": 30, "exponent": 16}),
}


@pytest.mark.parametrize("figure", sorted(PIXEL_FIGURES))
def test_per_pixel_lighting_is_the_oracle_at_pixel_centres(ff, tmp_path, figure):
    name, params = PIXEL_FIGURES[figure]
    scene = _figure(name, **params)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.oracle_errors(scene, image, passes)
    print(f"{figure}: max {errors['max']:.2e} over {errors['interior']} interior pixels, {errors['edge']} edge")
    assert errors["finite"] and errors["interior"] > 0.3 * (image[..., 3] > 0.5).sum()
    assert errors["max"] <= PIXEL_BOUND


def _vertex_scene(shade_model, two_sided=False, local_viewer=False, color_material="NONE", separate=False,
                  shininess=32.0, size=(120, 90)):
    """A smooth sphere (tris at the poles, quads), a cylinder with n-gon
    caps (its sides flat-shaded), under a point, a spot, a sun and a
    camera headlight."""
    import bmesh
    scene = harness.new_scene()
    ff = scene.fixed_function
    ff.two_sided, ff.local_viewer, ff.separate_specular = two_sided, local_viewer, separate
    scenes.add_camera(scene, location=(0.5, -5.0, 1.5), target=(0.0, 0.0, 0.0), lens=45)
    material = scenes.ff_material("M", shade_model=shade_model, diffuse=(0.7, 0.5, 0.3), specular=(0.6, 0.6, 0.6),
                                  shininess=shininess, ambient=(0.3, 0.3, 0.3), color_material=color_material)
    sphere = scenes.add_sphere(scene, material, location=(-0.8, 0.0, 0.2), segments=24, rings=12)
    if color_material != "NONE":
        colours = sphere.data.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
        rng = np.random.default_rng(0)
        count = len(sphere.data.vertices)
        colours.data.foreach_set("color", np.c_[rng.uniform(0, 1, (count, 3)), np.ones(count)].ravel())
    mesh = bpy.data.meshes.new("Cylinder")
    bm = bmesh.new()
    bmesh.ops.create_cone(bm, cap_ends=True, cap_tris=False, segments=10, radius1=0.7, radius2=0.7, depth=1.2)
    bm.to_mesh(mesh)
    bm.free()
    cylinder = bpy.data.objects.new("Cylinder", mesh)
    mesh.materials.append(material)
    scene.collection.objects.link(cylinder)
    cylinder.location, cylinder.rotation_euler = (1.0, 0.3, 0.0), (0.4, 0.3, 0.2)
    scenes.add_light(scene, "POINT", (2.0, -3.0, 2.0), constant_attenuation=0.6, linear_attenuation=0.15,
                     quadratic_attenuation=0.05, color=(1.0, 0.9, 0.8))
    scenes.add_light(scene, "SPOT", (-2.0, -3.0, 1.0), spot_size=math.radians(50), spot_exponent=6.0,
                     color=(0.9, 0.5, 0.2), ambient=(0.1, 0.1, 0.1))
    scenes.add_light(scene, "SUN", (0.5, -2.0, 3.0), color=(0.3, 0.4, 1.0))
    scenes.add_light(scene, "POINT", (0.3, 0.2, 0.0), name="Head", space="CAMERA", color=(0.5, 1.0, 0.5))
    harness.configure_exact_render(scene, *size)
    return scene


VERTEX_CASES = {
    "smooth": dict(shade_model="SMOOTH"),
    "flat: triangles, quads, n-gons": dict(shade_model="FLAT"),
    "smooth, two-sided, local viewer, glColor": dict(shade_model="SMOOTH", two_sided=True, local_viewer=True,
                                                     color_material="AMBIENT_AND_DIFFUSE"),
    "flat, two-sided, glColor of the last corner": dict(shade_model="FLAT", two_sided=True,
                                                        color_material="DIFFUSE"),
    "smooth, separate specular": dict(shade_model="SMOOTH", separate=True),
    "smooth, shininess 128": dict(shade_model="SMOOTH", shininess=128.0),
}


@pytest.mark.skipif(REASON is not None, reason=REASON or "")
@pytest.mark.parametrize("case", sorted(VERTEX_CASES))
def test_per_vertex_lighting_is_mesas_fixed_function_pipeline(ff, tmp_path, case):
    scene = _vertex_scene(**VERTEX_CASES[case])
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.mesa_errors(scene, image, mesa_pipeline.context(120, 90))
    print(f"{case}: max {errors['max']:.2e} over {errors['interior']} interior pixels; {errors['edge']} edge pixels "
          f"apart (max {errors['edge_max']:.1e}), {errors['switching']} on a switch, coverage differs at "
          f"{errors['coverage_differs']}")
    assert errors["interior"] > 1500
    assert errors["max"] <= MESA_BOUND
    assert errors["coverage_differs"] <= 5


# --------------------------------------------------------------------------
# Blender's startup scene, as users have it


def _startup(tmp_path, size=(160, 120)):
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    assert {"Cube", "Light", "Camera"} <= set(bpy.data.objects.keys()) and "Material" in bpy.data.materials
    scene.render.engine = engine_check.ENGINE
    scene.render.resolution_x, scene.render.resolution_y = size
    scene.render.resolution_percentage = 100
    compat.set_image_format(scene.render.image_settings, "OPEN_EXR_MULTILAYER")
    scene.render.image_settings.color_depth = "32"
    return scene


def test_startup_scene_draws_gl_default_material_with_its_viewport_colour(ff, tmp_path):
    scene = _startup(tmp_path)
    bpy.data.materials["Material"].diffuse_color = (0.2, 0.6, 0.9, 1.0)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "startup.exr")
    errors = engine_check.with_default_materials(scene, image, passes)
    assert errors["interior"] > 1000 and errors["max"] <= PIXEL_BOUND
    world = tuple(scene.world.color)
    assert np.allclose(image[0, 0], (*world, 1.0), atol=1e-6)  # the world's colour behind, opaque
    scene.render.film_transparent = True
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "transparent.exr")
    assert np.all(image[0, 0] == 0.0) and image[60, 80, 3] == 1.0
    assert not _report().problems


@pytest.mark.skipif(REASON is not None, reason=REASON or "")
def test_startup_cube_lit_per_vertex_is_mesas(ff, tmp_path):
    scene = _startup(tmp_path, (120, 90))
    material = bpy.data.materials["Material"]
    material.fixed_function.enabled = True
    material.fixed_function.shade_model = "SMOOTH"
    material.fixed_function.specular = (0.5, 0.5, 0.5)
    material.fixed_function.shininess = 10.0
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "cube.exr")
    errors = engine_check.mesa_errors(scene, image, mesa_pipeline.context(120, 90))
    assert errors["interior"] > 1000 and errors["max"] <= MESA_BOUND


def test_startup_cube_switched_engine_to_engine_syncs_without_error(ff, tmp_path):
    """The startup cube, subdivided and lit per vertex, switched from Cycles
    to the engine and back twice: each switch's sync succeeds (the
    Geometry Nodes group that goes with the modifier is forgotten, not read
    after its removal), the artist's modifier stays first, and both
    engines' renders are right."""
    from bl_ext.user_default.fixed_function.addon import sync
    from bl_ext.user_default.fixed_function.nodes import vertex_lighting
    from devtools import vertex_adapter
    scene = _startup(tmp_path, (48, 32))
    harness.configure_exact_render(scene, 48, 32)
    cube, material = bpy.data.objects["Cube"], bpy.data.materials["Material"]
    subdivision = cube.modifiers.new("Subdivision", "SUBSURF")
    subdivision.levels = subdivision.render_levels = 1
    material.fixed_function.enabled = True
    material.fixed_function.shade_model = "SMOOTH"
    bpy.context.view_layer.update()
    for _round in range(2):
        scene.render.engine = engine_check.ENGINE
        bpy.context.view_layer.update()  # the update handler syncs, as a click in the panel does
        assert sync.last_report.error is None, sync.last_report.error
        assert [m.name for m in cube.modifiers] == ["Subdivision"]
        image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
        errors = engine_check.check_frame(scene, image, passes)
        assert errors["interior"] > 30 and errors["max"] <= PIXEL_BOUND
        scene.render.engine = "CYCLES"
        bpy.context.view_layer.update()
        assert sync.last_report.error is None, sync.last_report.error
        assert cube.modifiers[0] == subdivision and len(vertex_lighting.generated_modifiers(cube)) == 1
        result = vertex_adapter.measure(scene, tmp_path / "cycles.exr")
        assert result["pixels"] > 30 and result["render_max"] <= PIXEL_BOUND


def test_a_mesh_left_in_edit_mode_draws_its_faces_as_cycles(ff, tmp_path):
    """A file saved with a mesh in Edit Mode opens in Edit Mode (glTF-Blender-IO's
    11_loose_geometry.blend: a cube's three faces, and a triangle of loose
    edges).  The evaluated object's mesh is then Blender's wrapper of the
    edit mesh, with no vertices of its own, and the engine drew nothing.
    It draws the faces as Cycles does (loose edges and points Cycles does
    not render either), and as it draws them in Object Mode."""
    scene = _startup(tmp_path, (80, 60))
    harness.configure_exact_render(scene, 80, 60)
    cube = bpy.data.objects["Cube"]
    corners = [tuple(v.co) for v in cube.data.vertices] + [(1.5, -0.6, 2.0), (2.5, -0.8, 1.4), (2.0, -0.5, 2.4)]
    mesh = bpy.data.meshes.new("Mixed")
    mesh.from_pydata(corners, [(8, 9), (9, 10), (10, 8)], [(0, 1, 3, 2), (2, 3, 7, 6), (2, 6, 4, 0)])
    mesh.materials.append(bpy.data.materials["Material"])
    bpy.data.materials["Material"].fixed_function.enabled = True  # Cycles lights it as GL (the node path)
    cube.data = mesh
    cube.rotation_euler = (0.0, 0.0, math.radians(200.0))  # the three faces towards the camera
    bpy.context.view_layer.objects.active = cube
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "object.exr")
    assert (image[..., 3] > 0.5).sum() > 300
    bpy.ops.object.mode_set(mode="EDIT")
    try:
        assert cube.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.is_editmode
        scene.render.engine = "CYCLES"
        errors = engine_check.cycles_errors(scene, tmp_path)
        drawn = errors["image"]
    finally:
        bpy.ops.object.mode_set(mode="OBJECT")
    assert errors["interior"] > 200 and errors["over_bound"] == 0, errors["max"]
    assert errors["coverage_differs"] <= 5, errors["coverage_differs"]
    assert np.array_equal(drawn, image)
    assert not _report().problems


def test_a_curve_instanced_twice_draws_both(scene, tmp_path):
    """A curve is drawn through its evaluated mesh (``to_mesh``), which a
    second ``to_mesh`` of the same object frees: two instances of one curve
    share the one read, and both draw, each as the oracle has it."""
    scenes.add_camera(scene, location=(0.0, -8.0, 0.0))
    material = scenes.ff_material("Disc", diffuse=(0.7, 0.4, 0.2))
    curve = bpy.data.curves.new("Disc", "CURVE")
    curve.dimensions, curve.fill_mode = "2D", "BOTH"
    spline = curve.splines.new("POLY")
    spline.points.add(11)
    for number, point in enumerate(spline.points):
        angle = 2.0 * math.pi * number / 12
        point.co = (math.cos(angle), math.sin(angle), 0.0, 1.0)
    spline.use_cyclic_u = True
    curve.materials.append(material)
    disc = bpy.data.objects.new("Disc", curve)
    disc.rotation_euler = (math.pi / 2, 0.0, 0.0)  # facing the camera
    group = bpy.data.collections.new("Discs")
    group.objects.link(disc)
    for x in (-1.5, 1.5):
        empty = bpy.data.objects.new(f"Discs {x}", None)
        empty.instance_type, empty.instance_collection = "COLLECTION", group
        empty.location = (x, 0.0, 0.0)
        scene.collection.objects.link(empty)
    scenes.add_light(scene, "SUN", location=(1.0, -3.0, 2.0))
    harness.configure_exact_render(scene, 64, 32)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "discs.exr")
    covered = image[..., 3] > 0.5
    assert covered[:, :32].sum() > 100 and covered[:, :32].sum() == covered[:, 32:].sum()
    errors = engine_check.oracle_errors(scene, image, passes)
    assert errors["interior"] > 150 and errors["max"] <= PIXEL_BOUND
    assert not _report().problems


# --------------------------------------------------------------------------
# What is drawn: the view layer's rules, instances, Geometry Nodes


def test_excluded_hidden_and_instanced_as_the_node_path_has_them(scene, tmp_path):
    """Collections excluded or hidden from render and objects hidden from
    render neither draw nor light; a collection instance draws its meshes
    and lights placed by the instancer; Geometry Nodes instances draw with
    their own material; all as the oracle (``scene_state``'s rules) has it."""
    scenes.add_camera(scene, location=(0.0, -9.0, 2.0), target=(0.0, 0.0, 0.0))
    red = scenes.ff_material("Red", diffuse=(0.8, 0.1, 0.1), specular=(0.5, 0.5, 0.5), shininess=20.0)
    blue = scenes.ff_material("Blue", diffuse=(0.1, 0.2, 0.8))
    scenes.add_sphere(scene, red, location=(-2.0, 0.0, 0.0), segments=16, rings=8)
    scenes.add_light(scene, "SUN", (1.0, -2.0, 3.0), color=(0.6, 0.6, 0.6))
    excluded = bpy.data.collections.new("Excluded")
    hidden = bpy.data.collections.new("Hidden")
    source = bpy.data.collections.new("Source")
    for collection in (excluded, hidden, source):
        scene.collection.children.link(collection)
    hidden.hide_render = True
    for collection, colour in ((excluded, (1.0, 0.0, 0.0)), (hidden, (0.0, 1.0, 0.0))):
        light = scenes.add_light(scene, "POINT", (0.0, -3.0, 1.0), color=colour, name=f"In {collection.name}")
        scene.collection.objects.unlink(light)
        collection.objects.link(light)
    scene.view_layers[0].layer_collection.children["Excluded"].exclude = True
    lamp = scenes.add_light(scene, "POINT", (0.0, -1.5, 0.5), color=(1.0, 0.8, 0.2), quadratic_attenuation=0.5,
                            name="Instanced lamp")
    ball = scenes.add_sphere(scene, blue, location=(0.0, 0.0, 0.0), radius=0.6, segments=16, rings=8, name="Ball")
    for obj in (lamp, ball):
        scene.collection.objects.unlink(obj)
        source.objects.link(obj)
    scene.view_layers[0].layer_collection.children["Source"].exclude = True
    instancer = bpy.data.objects.new("Instancer", None)
    instancer.instance_type, instancer.instance_collection = "COLLECTION", source
    instancer.location = (1.5, 0.0, 0.5)
    scene.collection.objects.link(instancer)
    ghost = scenes.add_sphere(scene, red, location=(2.5, 0.0, 1.5), radius=0.4, name="Ghost")
    ghost.hide_render = True
    grid = scenes.add_plane(scene, blue, location=(0.0, 1.0, -1.2), size=5.0, subdivisions=2, name="Grid")
    modifier = grid.modifiers.new("Instances", "NODES")
    modifier.node_group = _instance_on_points(red)
    harness.configure_exact_render(scene, 96, 64)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "rules.exr")
    errors = engine_check.oracle_errors(scene, image, passes)
    assert errors["interior"] > 1500 and errors["max"] <= PIXEL_BOUND
    from bl_ext.user_default.fixed_function.addon import scene_state
    drawn = {light.name for light in scene_state.gather(scene, scene.view_layers[0]).lights}
    assert drawn == {"Sun Light", "Instanced lamp"}


def _instance_on_points(material):
    """A Geometry Nodes group instancing small cubes with ``material`` on
    the mesh's points, realized and instanced alike."""
    tree, group_in, group_out = scenes.geometry_nodes_group("Cubes")
    cube = tree.nodes.new("GeometryNodeMeshCube")
    cube.inputs["Size"].default_value = (0.3, 0.3, 0.3)
    set_material = tree.nodes.new("GeometryNodeSetMaterial")
    set_material.inputs["Material"].default_value = material
    tree.links.new(cube.outputs[0], set_material.inputs["Geometry"])
    on_points = tree.nodes.new("GeometryNodeInstanceOnPoints")
    tree.links.new(group_in.outputs[0], on_points.inputs["Points"])
    tree.links.new(set_material.outputs[0], on_points.inputs["Instance"])
    join = tree.nodes.new("GeometryNodeJoinGeometry")
    tree.links.new(on_points.outputs[0], join.inputs[0])
    tree.links.new(group_in.outputs[0], join.inputs[0])
    tree.links.new(join.outputs[0], group_out.inputs[0])
    return tree


# --------------------------------------------------------------------------
# Kept across frames: meshes, programs; numbers are uniforms


def _timings_per_frame():
    records = []

    def record(*_args):
        records.append(dict(_report().timings))

    return records, record


def test_animation_renders_every_frame_with_no_sync_and_no_mesh_read(scene, tmp_path, no_auto_sync):
    """Keyframes on the camera, a light's colour and place, a material's
    colour and an object's transform: every frame of one animation render
    is the oracle's for that frame, and only the first reads a mesh or
    compiles a program."""
    from bl_ext.user_default.fixed_function.addon import sync
    camera = scenes.add_camera(scene, location=(0.0, -7.0, 2.0), target=(0.0, 0.0, 0.0))
    material = scenes.ff_material("Anim", diffuse=(0.7, 0.3, 0.2), specular=(0.6, 0.6, 0.6), shininess=30.0)
    sphere = scenes.add_sphere(scene, material, segments=24, rings=12)
    scenes.add_plane(scene, material, location=(0.0, 0.0, -1.0), size=6.0, subdivisions=3)
    light = scenes.add_light(scene, "POINT", (2.0, -3.0, 2.0), quadratic_attenuation=0.05)
    for frame, (x, colour, diffuse) in {1: (2.0, (1.0, 1.0, 1.0), (0.7, 0.3, 0.2)),
                                        3: (-2.0, (0.3, 0.6, 1.0), (0.2, 0.8, 0.3))}.items():
        light.location.x, light.data.color = x, colour
        material.fixed_function.diffuse = diffuse
        camera.location.x = x / 2.0
        sphere.location.z = frame * 0.2
        for owner, path in ((light, "location"), (light.data, "color"), (material.fixed_function, "diffuse"),
                            (camera, "location"), (sphere, "location")):
            owner.keyframe_insert(path, frame=frame)
    harness.configure_exact_render(scene, 80, 60)
    scene.render.engine = engine_check.ENGINE
    scene.view_layers[0].use_pass_z = True
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.filepath = str(tmp_path / "frame_")
    records, record = _timings_per_frame()
    bpy.app.handlers.render_post.append(record)
    synced = sync.last_report
    try:
        bpy.ops.render.render(animation=True)
    finally:
        bpy.app.handlers.render_post.remove(record)
    assert sync.last_report is synced  # nothing synced
    assert [r["mesh_reads"] for r in records] == [2, 0, 0]
    assert [r["programs_compiled"] for r in records] == [1, 0, 0]
    for frame in (1, 2, 3):
        scene.frame_set(frame)
        passes = harness.read_exr_passes(tmp_path / f"frame_{frame:04d}.exr")
        errors = engine_check.oracle_errors(scene, harness.combined(passes), passes)
        assert errors["interior"] > 1000 and errors["max"] <= PIXEL_BOUND, frame


def test_only_the_mesh_whose_geometry_changed_is_uploaded_again(scene, tmp_path, no_auto_sync):
    """A shape key animated on one object: each frame uploads that mesh
    alone, and draws it as it is at that frame."""
    scenes.add_camera(scene, location=(0.0, -6.0, 1.0), target=(0.0, 0.0, 0.0))
    material = scenes.ff_material("Shape", diffuse=(0.6, 0.6, 0.3), shade_model="SMOOTH")
    scenes.add_sphere(scene, material, location=(-1.2, 0.0, 0.0), segments=16, rings=8, name="Still")
    moving = scenes.add_sphere(scene, material, location=(1.2, 0.0, 0.0), segments=16, rings=8, name="Moving")
    moving.shape_key_add(name="Basis")
    key = moving.shape_key_add(name="Stretch")
    for point in key.data:
        point.co.z *= 1.6
    for frame, value in ((1, 0.0), (3, 1.0)):
        key.value = value
        key.keyframe_insert("value", frame=frame)
    scenes.add_light(scene, "SUN", (1.0, -2.0, 2.0))
    harness.configure_exact_render(scene, 64, 48)
    scene.render.engine = engine_check.ENGINE
    scene.frame_start, scene.frame_end = 1, 3
    scene.render.filepath = str(tmp_path / "shape_")
    records, record = _timings_per_frame()
    bpy.app.handlers.render_post.append(record)
    try:
        bpy.ops.render.render(animation=True)
    finally:
        bpy.app.handlers.render_post.remove(record)
    assert [r["mesh_reads"] for r in records] == [2, 1, 1]
    assert [r["mesh_uploads"] for r in records] == [2, 1, 1]
    scene.frame_set(2)
    passes = harness.read_exr_passes(tmp_path / "shape_0002.exr")
    from devtools import vertex_adapter
    reference = vertex_adapter.vertex_scene(scene).render()
    image = harness.combined(passes)
    inner = reference["hit"] & (reference["weights"].min(axis=-1) > 1e-3) & (image[..., 3] > 0.5)
    assert inner.sum() > 300
    assert np.abs(image[..., :3] - reference["image"]).max(axis=-1)[inner].max() <= PIXEL_BOUND


def test_a_second_render_reuses_meshes_and_programs_an_edit_changes_numbers(scene, tmp_path, no_auto_sync):
    material = scenes.ff_material("Edit", diffuse=(0.5, 0.5, 0.5), specular=(0.4, 0.4, 0.4), shininess=12.0)
    scenes.sphere_scene(scene, material, size=64, location=(2.0, -3.0, 2.0), quadratic_attenuation=0.1)
    engine_check.render(scene, tmp_path / "a.exr")  # the file is new: so are the engine's programs
    assert _report().compiled and "ms" in _report().lines()[-1]
    material.fixed_function.diffuse = (0.9, 0.1, 0.1)  # a number
    image, passes, _seconds = engine_check.render(scene, tmp_path / "b.exr")
    timings = _report().timings
    assert (timings["mesh_reads"], timings["mesh_uploads"], timings["programs_compiled"]) == (0, 0, 0)
    assert engine_check.oracle_errors(scene, image, passes)["max"] <= PIXEL_BOUND
    material.fixed_function.model = "LAMBERT"  # a term less: another program
    engine_check.render(scene, tmp_path / "c.exr")
    assert _report().timings["programs_compiled"] == 1


# --------------------------------------------------------------------------
# Samples, depth (the viewport: tests/test_engine_viewport.py)


def test_samples_antialias_as_the_oracle_averaged_over_the_same_offsets(scene, tmp_path):
    from core.projection import sample_offsets
    material = scenes.ff_material("AA", diffuse=(0.8, 0.7, 0.2), specular=(0.5, 0.5, 0.5), shininess=16.0)
    scenes.sphere_scene(scene, material, "SUN", size=64, samples=8, segments=32, rings=16,
                        camera=dict(location=(0.0, -6.0, 0.5)), location=(1.0, -2.0, 1.0))
    assert scene.fixed_function_render.samples == 8
    image, passes, _seconds = engine_check.render(scene, tmp_path / "aa.exr")
    errors = engine_check.oracle_errors(scene, image, passes, offsets=sample_offsets(8))
    assert errors["max"] <= PIXEL_BOUND and errors["interior"] > 400
    assert errors["edge_max"] <= 1.0 / 8 + PIXEL_BOUND  # a silhouette pixel: at most one sample sees otherwise
    edge = (image[..., 3] > 0.0) & (image[..., 3] < 1.0)
    assert edge.sum() > 50  # silhouettes partly covered
    assert np.abs(image[..., 3] - errors["coverage"]).max() <= 1.0 / 8 + 1e-6


def test_depth_is_the_distance_along_the_view_axis(scene, tmp_path):
    scenes.sphere_scene(scene, scenes.ff_material("Z"), "SUN", size=48, segments=32, rings=16,
                        camera=dict(location=(1.0, -6.0, 2.0)), location=(1.0, -2.0, 1.0))
    image, passes, _seconds = engine_check.render(scene, tmp_path / "z.exr")
    import oracle
    from devtools import oracle_adapter
    reference = oracle_adapter.oracle_scene(scene)
    surface = oracle.cast_camera_rays(reference.mesh, reference.camera, np.array([[0.5, 0.5]]))
    points = surface.position @ np.linalg.inv(reference.camera.matrix)[:3, :3].T + \
        np.linalg.inv(reference.camera.matrix)[:3, 3]
    depth = engine_check.depth_pass(passes).reshape(-1)
    hit = surface.hit & (image[..., 3].reshape(-1) > 0.5)
    assert hit.sum() > 250
    assert np.abs(depth[hit] + points[hit, 2]).max() <= 1e-5 * 7.0
    assert np.all(depth[~surface.hit & (image[..., 3].reshape(-1) == 0.0)] == 1e10)


# --------------------------------------------------------------------------
# What the engine cannot draw, bad input


def test_what_cannot_be_drawn_is_one_line_and_a_defined_fallback(scene, tmp_path):
    """A procedural texture draws untextured (the texture's default, white),
    a curve without geometry is left out, both said once; a text object
    draws through its mesh."""
    scenes.add_camera(scene, location=(0.0, -8.0, 0.0))
    textured = scenes.ff_material("Noise", diffuse=(0.8, 0.8, 0.8), texture_mode="MODULATE")
    scenes.add_sphere(scene, textured, location=(-1.5, 0.0, 0.0), segments=16, rings=8)
    bpy.ops.fixed_function.sync()
    from bl_ext.user_default.fixed_function.nodes.texture import texture_node
    noise = textured.node_tree.nodes.new("ShaderNodeTexNoise")
    textured.node_tree.links.new(noise.outputs["Color"], texture_node(textured.node_tree).inputs["Texture Color"])
    curve = bpy.data.objects.new("Empty curve", bpy.data.curves.new("Empty curve", "CURVE"))
    scene.collection.objects.link(curve)
    text = bpy.data.objects.new("Text", bpy.data.curves.new("Text", "FONT"))
    text.data.body = "GL"
    text.data.materials.append(scenes.ff_material("Letters", diffuse=(0.2, 0.8, 0.2)))
    text.location, text.rotation_euler = (0.8, 0.0, -0.3), (math.pi / 2, 0.0, 0.0)
    scene.collection.objects.link(text)
    scenes.add_light(scene, "SUN", (0.0, -2.0, 1.0))
    harness.configure_exact_render(scene, 96, 64)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "fallback.exr")
    problems = _report().problems
    assert sum("Noise Texture" in line and "untextured" in line for line in problems) == 1, problems
    assert sum("'Empty curve'" in line for line in problems) == 1, problems
    textured.fixed_function.texture_mode = "NONE"
    bpy.data.objects.remove(curve)  # (the oracle reads meshes only)
    plain, _passes, _seconds = engine_check.render(scene, tmp_path / "plain.exr")
    assert np.abs(image - plain).max() <= 1e-6
    errors = engine_check.oracle_errors(scene, plain, passes)
    assert errors["max"] <= PIXEL_BOUND and (image[24:40, 50:80, 3] > 0.5).sum() > 20  # the letters drew


def test_bad_input_draws_finite_and_as_the_oracle(scene, tmp_path):
    """NaN and infinite settings (read as their defaults), a NaN and an
    infinite colour attribute (glColor clamps them: NaN to 1), zero
    custom normals, degenerate faces and a light on the surface."""
    scenes.add_camera(scene, location=(0.0, -6.0, 2.0), target=(0.0, 0.0, 0.0))
    material = scenes.ff_material("Bad", color_material="DIFFUSE", specular=(0.3, 0.3, 0.3), shininess=5.0)
    for name in ("ambient", "emission"):
        setattr(material.fixed_function, name, (math.nan, math.inf, 0.5))
    material.fixed_function.shininess = math.nan
    plane = scenes.add_plane(scene, material, size=4.0, subdivisions=5)
    colours = plane.data.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
    values = np.tile([0.5, 0.3, 0.2, 1.0], (len(plane.data.vertices), 1))
    values[7], values[20] = (math.nan, 0.2, 0.2, 1.0), (math.inf, -1.0, 0.4, 1.0)
    colours.data.foreach_set("color", values.ravel())
    degenerate = bpy.data.meshes.new("Degenerate")
    degenerate.from_pydata([(0, 0, 0), (1, 0, 0), (2, 0, 0), (0.5, 0, 0.5), (0.5, 0, 0.5)],
                           [], [(0, 1, 2), (0, 3, 4)])
    degenerate.materials.append(material)
    scene.collection.objects.link(bpy.data.objects.new("Degenerate", degenerate))
    ball = scenes.add_sphere(scene, material, location=(-1.0, 0.0, 1.0), radius=0.5, segments=16, rings=8)
    on_surface = ball.matrix_world @ ball.data.vertices[40].co
    scenes.add_light(scene, "POINT", tuple(on_surface), constant_attenuation=0.0, quadratic_attenuation=1.0,
                     name="On the surface")
    light = scenes.add_light(scene, "SUN", (1.0, -2.0, 3.0))
    light.data.fixed_function.diffuse = (math.nan, 0.5, 0.5)
    harness.configure_exact_render(scene, 80, 60)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "bad.exr")
    assert np.isfinite(image).all()
    errors = engine_check.oracle_errors(scene, image, passes)
    assert errors["interior"] > 1000 and errors["max"] <= PIXEL_BOUND


def test_the_node_paths_vertex_modifier_is_left_out_while_the_engine_renders(scene, tmp_path):
    """Per-vertex materials: the engine lights vertices itself, so the
    node path's Geometry Nodes modifier (evaluated each frame) goes while
    the scene renders with the engine and comes back for Cycles."""
    from bl_ext.user_default.fixed_function.nodes import vertex_lighting
    scenes.add_camera(scene)
    sphere = scenes.add_sphere(scene, scenes.ff_material("Gouraud", shade_model="SMOOTH"), segments=16, rings=8)
    scenes.add_light(scene, "SUN", (1.0, -2.0, 1.0))
    harness.configure_exact_render(scene, 48, 48)
    bpy.ops.fixed_function.sync()
    assert vertex_lighting.generated_modifiers(sphere)
    scene.render.engine = engine_check.ENGINE
    bpy.context.view_layer.update()  # the update handler syncs
    assert not vertex_lighting.generated_modifiers(sphere)
    scene.render.engine = "CYCLES"
    bpy.context.view_layer.update()
    assert vertex_lighting.generated_modifiers(sphere)
    from devtools import vertex_adapter
    result = vertex_adapter.measure(scene, tmp_path / "cycles.exr")
    assert result["render_max"] <= PIXEL_BOUND and result["pixels"] > 200


# Imported assets: a Principled BSDF whose Base Color is an Image Texture


@pytest.mark.parametrize("interpolation", ["Linear", "Cubic"])
def test_a_byte_srgb_texture_reads_as_in_cycles(ff, tmp_path, interpolation):
    """Cycles interpolates an sRGB byte image as stored and converts the
    result to linear (its compress-as-sRGB images): so does the engine."""
    scene = scenes.textured_startup_cube(interpolation=interpolation)
    errors = engine_check.cycles_errors(scene, tmp_path)
    assert errors["interior"] > 300
    assert errors["over_bound"] == 0, errors["excess"]
    assert not _report().problems



@pytest.mark.parametrize("shade_model", ["PIXEL", "SMOOTH"])
def test_check_gives_the_oracle_the_texture_the_engine_samples(ff, tmp_path, shade_model):
    """--check of a textured frame: the oracle lights with the texels at its
    own surface points (the UV map, the image's interpolation), so the
    engine's frame is within the bound where the texture shows, lit per
    pixel or per vertex."""
    scene = scenes.textured_startup_cube()
    bpy.data.materials["Material"].fixed_function.shade_model = shade_model
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.check_frame(scene, image, passes)
    assert errors["interior"] > 300 and errors["materials"] == ["Material"]
    assert errors["max"] <= PIXEL_BOUND


@pytest.mark.parametrize("shade_model", ["PIXEL", "SMOOTH"])
def test_check_leaves_out_a_material_the_engine_draws_untextured(ff, tmp_path, shade_model):
    """An Image Texture whose vector comes through a Combine XYZ (as the
    glTF importer wires per-axis wrapping) is not drawn by the engine: it
    draws the material untextured and says so, and its --check must not
    compare that with the oracle as if it were the node path's image (it
    passed, 0.9 off the node path): the material is named and left out."""
    scene = scenes.textured_startup_cube()
    tree = bpy.data.materials["Material"].node_tree
    image_node = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeTexImage")
    combine = tree.nodes.new("ShaderNodeCombineXYZ")
    tree.links.new(combine.outputs[0], image_node.inputs["Vector"])
    bpy.data.materials["Material"].fixed_function.shade_model = shade_model
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.check_frame(scene, image, passes)
    assert errors["interior"] == 0 and errors["materials"] == [], errors["materials"]
    (note,) = errors["notes"]
    assert note.startswith("material 'Material': the engine draws it untextured (") and note.endswith("not compared")


# --------------------------------------------------------------------------
# Visibility: camera rays, holdout, indirect only (as Cycles has them)


def _layer_collection(scene, name: str, objects: list) -> bpy.types.LayerCollection:
    collection = bpy.data.collections.new(name)
    scene.collection.children.link(collection)
    for obj in objects:
        for owner in obj.users_collection:
            owner.objects.unlink(obj)
        collection.objects.link(obj)
    return scene.view_layers[0].layer_collection.children[name]


def test_camera_visibility_holdout_and_indirect_only_are_cycles(scene, tmp_path):
    """A back plane behind: an object with Visibility > Camera off, and one
    in an Indirect Only collection, are not drawn (the plane shows
    through); an object Holdout and one in a Holdout collection are
    transparent black (alpha 0, colour 0, Depth 1e10) and hide the plane
    behind them; a collection instance whose instancer is camera-invisible
    is not drawn, one whose instancer is a holdout is one; a vertex
    instancer that does not show itself in renders draws its instances
    only.  All as Cycles renders the node path, with an opaque film."""
    scenes.add_camera(scene, location=(0.0, -9.0, 0.0), target=(0.0, 0.0, 0.0), lens=40)
    wall = scenes.ff_material("Wall", diffuse=(0.6, 0.6, 0.5), specular=(0.3, 0.3, 0.3), shininess=12.0)
    balls = scenes.ff_material("Balls", diffuse=(0.8, 0.2, 0.1))
    scenes.add_plane(scene, wall, location=(0.0, 2.0, 0.0), size=14.0, name="Back").rotation_euler = \
        (math.pi / 2, 0.0, 0.0)
    placed = {}
    for name, x, z in (("Seen", -2.4, 1.2), ("Camera off", 0.0, 1.2), ("Holdout", 2.4, 1.2),
                       ("In holdout", -2.4, -1.2), ("Indirect", 0.0, -1.2), ("Source ball", 2.4, -1.2)):
        placed[name] = scenes.add_sphere(scene, balls, location=(x, 0.0, z), radius=0.8, segments=16, rings=8,
                                         name=name)
    placed["Camera off"].visible_camera = False
    placed["Holdout"].is_holdout = True
    _layer_collection(scene, "Holdouts", [placed["In holdout"]]).holdout = True
    _layer_collection(scene, "Indirects", [placed["Indirect"]]).indirect_only = True
    source = _layer_collection(scene, "Source", [placed["Source ball"]])
    source.exclude = True
    for name, offset, flag in (("Hidden instancer", (-2.4, -0.5, 0.0), "visible_camera"),
                               ("Holdout instancer", (0.0, -0.5, 0.0), "is_holdout")):
        instancer = bpy.data.objects.new(name, None)
        instancer.instance_type, instancer.instance_collection = "COLLECTION", source.collection
        instancer.location = offset
        setattr(instancer, flag, flag == "is_holdout")
        scene.collection.objects.link(instancer)
    verts = scenes.add_plane(scene, balls, location=(0.0, -0.5, 0.0), size=1.2, name="Vertex instancer")
    verts.rotation_euler = (math.pi / 2, 0.0, 0.0)
    verts.instance_type, verts.show_instancer_for_render = "VERTS", False
    scenes.add_sphere(scene, balls, radius=0.2, segments=12, rings=6, name="On each vertex").parent = verts
    scenes.add_light(scene, "POINT", (1.0, -4.0, 3.0), color=(1.0, 0.9, 0.8))
    harness.configure_exact_render(scene, 96, 64)
    scene.render.film_transparent = False
    for layer in scene.view_layers:
        layer.use_pass_z = True
    errors = engine_check.cycles_errors(scene, tmp_path)
    image, cycles = errors["image"], errors["cycles"]
    assert errors["interior"] > 2000 and errors["over_bound"] == 0, errors["excess"]
    assert errors["coverage_differs"] <= 10, errors["coverage_differs"]
    holes = image[..., 3] == 0.0
    assert holes.sum() > 3 * 150 and (cycles[holes, 3] < 0.5).mean() > 0.98  # the three holdouts' holes
    assert np.all(image[holes] == 0.0) and np.all(cycles[holes & (cycles[..., 3] == 0.0)] == 0.0)
    depth = engine_check.depth_pass(harness.read_exr_passes(tmp_path / "engine.exr"))
    cycles_depth = engine_check.depth_pass(harness.read_exr_passes(tmp_path / "cycles.exr"))
    assert np.all(depth[holes] == 1e10) and np.all(cycles_depth[holes & (cycles[..., 3] == 0.0)] == 1e10)
    assert not _report().problems, _report().problems


# Texture alpha: Cycles stores an image's colour premultiplied by its alpha
# (associated) and divides it out again only where the Alpha output is linked


TEXTURE_ALPHA_CASES = {
    "byte sRGB, Color only (Modulate)": dict(),
    "byte sRGB, Alpha linked, Modulate (read as unlinked)": dict(link_alpha=True),
    "byte sRGB, Alpha linked, Decal": dict(link_alpha=True, mode="DECAL"),
    "float, Color only": dict(float_buffer=True),
    "float, Alpha linked, Decal": dict(float_buffer=True, link_alpha=True, mode="DECAL"),
    "byte, Color only, channel packed": dict(alpha_mode="CHANNEL_PACKED"),
    "byte, Alpha linked, Decal, channel packed": dict(alpha_mode="CHANNEL_PACKED", link_alpha=True, mode="DECAL"),
    "byte, Alpha linked, Decal, alpha ignored": dict(alpha_mode="NONE", link_alpha=True, mode="DECAL"),
    "byte, Alpha linked, Decal, premultiplied": dict(alpha_mode="PREMUL", link_alpha=True, mode="DECAL"),
    "byte Non-Color, Alpha linked, Decal": dict(colorspace="Non-Color", link_alpha=True, mode="DECAL"),
    "byte, Color only, Closest": dict(interpolation="Closest"),
    "PNG file, Color only": dict(file="png"),
    "PNG file, Alpha linked, Decal": dict(file="png", link_alpha=True, mode="DECAL"),
    "EXR file, Alpha linked, Decal": dict(file="exr", float_buffer=True, link_alpha=True, mode="DECAL"),
    "float, Alpha linked, Decal, Cubic": dict(float_buffer=True, link_alpha=True, mode="DECAL",
                                              interpolation="Cubic"),
}


@pytest.mark.parametrize("case", sorted(TEXTURE_ALPHA_CASES))
def test_texture_alpha_is_read_as_cycles_reads_it(ff, tmp_path, case):
    """Texels of alpha 0.05 to 1, each alpha mode, Color alone or Color and
    Alpha linked (which Cycles sees linked only where the texture
    environment reads it: Decal): the engine's frame is Cycles' node
    path's."""
    params = {"link_alpha": False, **TEXTURE_ALPHA_CASES[case]}
    mode, file = params.pop("mode", None), params.pop("file", None)
    scene = scenes.textured_startup_cube(alpha=0.05, **params)
    if file is not None:  # the same texels in a file of its own, as an imported asset has them
        node = next(n for n in bpy.data.materials["Material"].node_tree.nodes if n.bl_idname == "ShaderNodeTexImage")
        packed = node.image
        packed.filepath_raw = str(tmp_path / f"texels.{file}")
        packed.file_format = "PNG" if file == "png" else "OPEN_EXR"
        packed.save()
        node.image = bpy.data.images.load(str(tmp_path / f"texels.{file}"))  # its alpha mode as Blender reads it
    if mode is not None:
        bpy.data.materials["Material"].fixed_function.texture_mode = mode
        bpy.ops.fixed_function.sync()
    closest = params.get("interpolation") == "Closest"
    errors = engine_check.cycles_errors(scene, tmp_path, jump=0.02 if closest else None)
    print(f"{case}: max {errors['max']:.2e} over {errors['interior']} pixels")
    assert errors["interior"] > (150 if closest else 300)
    assert errors["over_bound"] == 0, errors["excess"]
    assert not _report().problems
    checked = engine_check.check_frame(scene, errors["image"], harness.read_exr_passes(tmp_path / "engine.exr"))
    assert checked["interior"] > 100 and checked["max"] <= PIXEL_BOUND  # --check's oracle reads it alike


# --------------------------------------------------------------------------
# Settings the engine does not draw: one line each, always


def test_each_setting_not_drawn_is_one_line(scene, tmp_path):
    """Motion blur, depth of field, a light's blocker collection, hair
    particles and a shadow catcher: the frame renders (the catcher as
    any object), and each is one line of the report,
    every render (not only the first).  An emitter that does not show
    itself in renders is not drawn."""
    camera = scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    ball = scenes.add_sphere(scene, scenes.ff_material("Ball"), segments=16, rings=8, name="Ball")
    light = scenes.add_light(scene, "SUN", (1.0, -2.0, 3.0), name="Sun")
    catcher = scenes.add_plane(scene, scenes.ff_material("Ground"), location=(1.6, 0.0, 0.0), size=0.8,
                               name="Ground")
    catcher.rotation_euler = (math.pi / 2, 0.0, 0.0)
    harness.configure_exact_render(scene, 48, 32)
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "plain.exr")
    assert not _report().problems, _report().problems
    scene.render.use_motion_blur = True
    camera.data.dof.use_dof = True
    blockers = bpy.data.collections.new("Blockers")
    light.light_linking.blocker_collection = blockers
    hair = ball.modifiers.new("Hair", "PARTICLE_SYSTEM").particle_system
    hair.settings.type = "HAIR"
    hair.settings.count = 10
    catcher.is_shadow_catcher = True
    expected = ["Motion blur: one sample draws the frame's instant, nothing blurred (raise Samples to draw it)",
                "Camera 'Camera' has depth of field: one sample sees through the lens's centre, everything in focus "
                "(raise Samples to draw it)",
                "Light 'Sun' has a blocker collection (shadow linking): not drawn, the engine casts no shadows",
                f"Object 'Ball' has hair (particle system {hair.name!r}): not drawn",
                "Object 'Ground' is a shadow catcher: not drawn as one, it is lit as any object"]
    for _render in range(2):
        drawn, _passes, _seconds = engine_check.render(scene, tmp_path / "settings.exr")
        assert sorted(_report().problems) == sorted(expected)
    assert np.abs(drawn - image).max() <= 1e-6 and (image[..., 3] > 0.5).sum() > 300
    ball.show_instancer_for_render = False  # Visibility > Show Emitter off in renders: Cycles leaves it out
    hidden, _passes, _seconds = engine_check.render(scene, tmp_path / "emitter.exr")
    ball.hide_render = True
    without, _passes, _seconds = engine_check.render(scene, tmp_path / "without.exr")
    assert np.array_equal(hidden, without) and (hidden[..., 3] > 0.5).sum() > 20


def test_light_linking_receivers_are_cycles_light_sets(scene, tmp_path):
    """Light linking (Light > Light Linking > Receivers), as Blender's light
    sets define it: a light whose receiver collection includes objects
    lights only those (an object of a child collection takes the child's
    state), one whose collection only excludes lights all but those, an
    unlinked light lights all; one material shared by every object.  The
    engine's frame is, object by object, Cycles' node path rendered with
    exactly the lights that object receives."""
    scenes.add_camera(scene, location=(0.0, -9.0, 0.0), target=(0.0, 0.0, 0.0), lens=40)
    shared = scenes.ff_material("Shared", diffuse=(0.7, 0.7, 0.7), specular=(0.4, 0.4, 0.4), shininess=16.0,
                                ambient=(0.2, 0.2, 0.2))
    balls = {name: scenes.add_sphere(scene, shared, location=(x, 0.0, 0.0), radius=0.9, segments=24, rings=12,
                                     name=name)
             for name, x in (("Included", -3.0), ("In child", -1.0), ("Excluded", 1.0), ("Other", 3.0))}
    red = scenes.add_light(scene, "POINT", (-1.0, -4.0, 2.0), color=(1.0, 0.3, 0.2), ambient=(0.2, 0.0, 0.0),
                           name="Red")
    blue = scenes.add_light(scene, "SUN", (1.0, -2.0, 2.0), color=(0.2, 0.4, 1.0), name="Blue")
    scenes.add_light(scene, "POINT", (3.0, -5.0, -1.0), color=(0.3, 0.5, 0.3), name="Green")
    includes, child, excludes = (bpy.data.collections.new(n) for n in ("Includes", "Child", "Excludes"))
    includes.objects.link(balls["Included"])
    includes.objects.link(balls["Excluded"])  # listed, then excluded: lit by neither Red nor Blue
    includes.children.link(child)
    child.objects.link(balls["In child"])
    includes.collection_objects[1].light_linking.link_state = "EXCLUDE"
    excludes.objects.link(balls["Excluded"])
    excludes.collection_objects[0].light_linking.link_state = "EXCLUDE"
    red.light_linking.receiver_collection = includes
    blue.light_linking.receiver_collection = excludes
    receives = {("Red", "Blue", "Green"): ("Included", "In child"), ("Green",): ("Excluded",),
                ("Blue", "Green"): ("Other",)}
    harness.configure_exact_render(scene, 120, 40)
    for number, ball in enumerate(balls.values()):
        ball.pass_index = number + 1
    scene.view_layers[0].use_pass_object_index = True
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    assert not _report().problems, _report().problems
    reference, index = np.zeros_like(image), np.zeros(image.shape[:2])
    lights = [o for o in scene.objects if o.type == "LIGHT"]
    for lit, receivers in receives.items():
        for light in lights:
            light.hide_render = light.name not in lit
        scene.render.engine = "CYCLES"
        bpy.ops.fixed_function.sync()
        passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
        cycles = harness.combined(passes)
        pass_index = np.rint(next(v for k, v in passes.items() if k.endswith(compat.OBJECT_INDEX_PASS))[..., 0])
        for name in receivers:
            chosen = pass_index == balls[name].pass_index
            reference[chosen], index[chosen] = cycles[chosen], balls[name].pass_index
    padded = np.pad(index, 1, constant_values=-1)
    h, w = index.shape
    inside = np.all([padded[dy:dy + h, dx:dx + w] == index for dy in range(3) for dx in range(3)], axis=0)
    interior = inside & (index > 0) & (image[..., 3] > 0.5)
    error = np.abs(image[..., :3] - reference[..., :3]).max(axis=-1)
    step = np.max([np.abs(np.roll(image[..., :3], shift, axis) - image[..., :3]).max(axis=-1)
                   for shift in (1, -1) for axis in (0, 1)], axis=0)
    bound = PIXEL_BOUND + (engine_check.CYCLES_OFFSET + 5e-4) * step
    for name, ball in balls.items():
        assert (interior & (index == ball.pass_index)).sum() > 150, name
    assert np.all(error[interior] <= bound[interior]), error[interior].max()
    for light in lights:
        light.hide_render = False
    checked = engine_check.check_frame(scene, image, harness.read_exr_passes(tmp_path / "engine.exr"))
    assert checked["interior"] == 0 and checked["notes"] == [  # --check: the oracle lights every object
        "material 'Shared': light linking keeps 'Blue', 'Red' from some of its objects, which the oracle lights: "
        "not compared"]


def test_depth_of_field_averages_the_lens_as_the_oracle_does(scene, tmp_path):
    """Depth of field by the accumulation buffer: with 8 samples each pass
    looks through its own point of the aperture (Cycles' thin lens: radius
    focal length / 2 f-stop, the focus object's distance).  The reference:
    the oracle's pinhole camera put at that lens point, its frame shifted
    so the focal plane stays, at that sample's pixel offset, averaged.  The
    sphere in focus stays sharp, the one before it is blurred."""
    from core import projection
    camera = scenes.add_camera(scene, location=(0.0, -8.0, 0.0), lens=50)
    material = scenes.ff_material("Balls", diffuse=(0.7, 0.5, 0.3), specular=(0.5, 0.5, 0.5), shininess=20.0)
    focused = scenes.add_sphere(scene, material, location=(-0.9, 0.0, 0.0), radius=0.7, segments=24, rings=12)
    scenes.add_sphere(scene, material, location=(1.0, -4.5, 0.0), radius=0.35, segments=24, rings=12)
    scenes.add_light(scene, "POINT", (1.0, -5.0, 2.0), color=(1.0, 0.9, 0.8))
    harness.configure_exact_render(scene, 64, 40)
    scene.fixed_function_render.samples = 8
    camera.data.dof.use_dof, camera.data.dof.focus_object, camera.data.dof.aperture_fstop = True, focused, 0.15
    image, passes, _seconds = engine_check.render(scene, tmp_path / "dof.exr")
    assert not _report().problems, _report().problems
    offsets, (lens, focus) = projection.sample_offsets(8), (projection.lens_points(8), 8.0)
    radius = 50e-3 / (2.0 * 0.15)
    frame = np.array([tuple(c) for c in camera.data.view_frame(scene=scene)])
    width = (frame[0, 0] - frame[3, 0]) / -frame[0, 2]  # the frame's width at distance 1
    colours, coverages = [], []
    home = camera.matrix_world.copy()
    for offset, point in zip(offsets, lens * radius):
        camera.matrix_world = home @ mathutils.Matrix.Translation((point[0], point[1], 0.0))
        camera.data.shift_x, camera.data.shift_y = -point[0] / (focus * width), -point[1] / (focus * width)
        bpy.context.view_layer.update()
        errors = engine_check.oracle_errors(scene, image, passes, offsets=np.array([offset]))
        colours.append(errors["reference"])
        coverages.append(errors["coverage"])
    reference, coverage = np.mean(colours, axis=0), np.mean(coverages, axis=0)
    every = np.all(np.array(coverages) == 1.0, axis=0)
    h, w = every.shape
    padded = np.pad(every, 1)
    inside = np.all([padded[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=0)
    error = np.abs(image[..., :3] - reference).max(axis=-1)
    assert inside.sum() > 200 and error[inside].max() <= PIXEL_BOUND, error[inside].max()
    blurred = (coverage > 0.0) & (coverage < 1.0)
    assert blurred[:, 32:].sum() > 3 * blurred[:, :32].sum() > 0  # the near sphere is out of focus
    assert np.mean(np.abs(image[..., 3] - coverage)[blurred] <= 1e-6) > 0.9


def test_motion_blur_averages_the_shutter_as_the_oracle_does(scene, tmp_path):
    """Motion blur by the accumulation buffer: with 8 samples each pass is
    the scene at its own time within the shutter (a full frame, centred on
    the frame), the sphere keyframed across the image.  The reference: the
    oracle at each sample's time and pixel offset, averaged.  The sphere is
    smeared along its path, not across it."""
    from core import projection
    scenes.add_camera(scene, location=(0.0, -8.0, 0.0), lens=50)
    material = scenes.ff_material("Ball", diffuse=(0.7, 0.5, 0.3), specular=(0.5, 0.5, 0.5), shininess=20.0)
    ball = scenes.add_sphere(scene, material, radius=0.6, segments=24, rings=12, name="Ball")
    for frame, x in ((1, -0.4), (3, 0.4)):
        ball.location.x = x
        ball.keyframe_insert("location", index=0, frame=frame)
    scenes.add_light(scene, "POINT", (1.0, -5.0, 2.0), color=(1.0, 0.9, 0.8))
    harness.configure_exact_render(scene, 64, 40)
    scene.fixed_function_render.samples = 8
    scene.render.use_motion_blur, scene.render.motion_blur_shutter = True, 1.0
    scene.frame_set(2)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "blur.exr")
    assert not _report().problems, _report().problems
    assert scene.frame_current == 2 and scene.frame_subframe == 0.0
    colours, coverages = [], []
    for offset, when in zip(projection.sample_offsets(8), projection.shutter_times(8, 1.0)):
        scene.frame_set(int(math.floor(2 + when)), subframe=2 + when - math.floor(2 + when))
        errors = engine_check.oracle_errors(scene, image, passes, offsets=np.array([offset]))
        colours.append(errors["reference"])
        coverages.append(errors["coverage"])
    scene.frame_set(2)
    reference, coverage = np.mean(colours, axis=0), np.mean(coverages, axis=0)
    every = np.all(np.array(coverages) == 1.0, axis=0)
    h, w = every.shape
    padded = np.pad(every, 1)
    inside = np.all([padded[dy:dy + h, dx:dx + w] for dy in range(3) for dx in range(3)], axis=0)
    error = np.abs(image[..., :3] - reference).max(axis=-1)
    assert inside.sum() > 20 and error[inside].max() <= PIXEL_BOUND, error[inside].max()
    blurred = (coverage > 0.0) & (coverage < 1.0)
    assert blurred[h // 2].sum() > 2 * blurred[:, w // 2].sum() > 0  # smeared along x, the way it moves
    assert np.mean(np.abs(image[..., 3] - coverage)[blurred] <= 1e-6) > 0.9

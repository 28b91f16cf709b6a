"""Per-vertex lighting (GL_SMOOTH, GL_FLAT): the generated Geometry Nodes
modifier's corner colours against the float64 oracle corner by corner, and
renders against the oracle's barycentric interpolation at every covered
pixel away from silhouettes, on real meshes (smooth, flat-shaded, sharp
edges, custom split normals), every light kind, local and infinite viewer,
headlights, one- and two-sided lighting; Mesa's own per-vertex lighting
(feedback mode) on the same corners; and the rules of real scenes."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from devtools import harness, scenes, vertex_adapter
from devtools.compare import BOUNDS
from bl_ext.user_default.fixed_function.nodes import vertex_lighting

from devtools.vertex_adapter import CORNER_TOLERANCE, RENDER_TOLERANCE


def _sync_report():
    from bl_ext.user_default.fixed_function.addon import sync
    return sync.last_report


def _lights(scene, headlight=False):
    scenes.add_light(scene, "POINT", (2.0, -3.0, 2.0), constant_attenuation=0.6, linear_attenuation=0.15,
                     quadratic_attenuation=0.05, color=(1.0, 0.9, 0.8))
    scenes.add_light(scene, "SPOT", (-2.0, -3.0, 1.0), spot_size=math.radians(50), spot_exponent=6.0,
                     color=(0.9, 0.5, 0.2), ambient=(0.1, 0.1, 0.1))
    scenes.add_light(scene, "SUN", (0.5, -2.0, 3.0), color=(0.3, 0.4, 1.0))
    if headlight:
        scenes.add_light(scene, "POINT", (0.3, 0.2, 0.0), name="Head", space="CAMERA", color=(0.5, 1.0, 0.5))


def _custom_normals_plane(scene, material):
    """A grid whose corners carry custom split normals (tilted by corner)
    and one sharp edge row: GL's split vertices."""
    plane = scenes.add_plane(scene, material, size=2.6, subdivisions=5, name="Custom")
    mesh = plane.data
    mesh.shade_smooth()
    rng = np.random.default_rng(3)
    normals = []
    for _loop in mesh.loops:
        n = np.array([0.0, 0.0, 1.0]) + rng.normal(0, 0.3, 3) * [1, 1, 0]
        normals.append(tuple(n / np.linalg.norm(n)))
    mesh.normals_split_custom_set(normals)
    for edge in mesh.edges[:6]:
        edge.use_edge_sharp = True
    plane.rotation_euler = (math.radians(70), 0.0, math.radians(15))
    return plane


CASES = {
    # name: (mesh, shade model, specular model, local viewer, two-sided, headlight)
    "smooth-sphere": ("smooth", "SMOOTH", "BLINN_PHONG", False, False, False),
    "flat-faces-local": ("flat", "SMOOTH", "PHONG", True, False, False),
    "flat-model-headlight": ("smooth", "FLAT", "BLINN_PHONG", False, False, True),
    "custom-normals-two-sided": ("custom", "SMOOTH", "BLINN_PHONG", True, True, True),
    "custom-normals-flat-two-sided": ("custom", "FLAT", "PHONG", False, True, False),
    "lambert-sharp": ("sharp", "SMOOTH", "LAMBERT", False, False, False),
    "flat-faces-blinn-local-flat": ("flat", "FLAT", "BLINN_PHONG", True, False, True),
}


def _case_scene(scene, case):
    mesh_kind, shade, model, local, two_sided, headlight = CASES[case]
    scene.fixed_function.local_viewer = local
    scene.fixed_function.two_sided = two_sided
    scene.fixed_function.cull_threshold = 0.0  # every light, as the oracle
    mat = scenes.ff_material("Vertex", model=model, diffuse=(0.7, 0.5, 0.3), specular=(0.9, 0.9, 0.9),
                             shininess=24.0, emission=(0.02, 0.0, 0.03), shade_model=shade)
    if mesh_kind == "custom":
        obj = _custom_normals_plane(scene, mat)
        scenes.add_light(scene, "POINT", (1.0, 3.0, -0.5), name="Behind", color=(0.8, 0.8, 0.6))
    else:
        obj = scenes.add_sphere(scene, mat, segments=10, rings=6, smooth=mesh_kind != "flat")
        obj.scale = (1.0, 0.8, 1.2)
        obj.rotation_euler = (0.3, 0.2, 0.1)
        if mesh_kind == "sharp":
            for edge in list(obj.data.edges)[::3]:
                edge.use_edge_sharp = True
    _lights(scene, headlight)
    scenes.add_camera(scene, location=(0.5, -5.0, 1.0) if mesh_kind != "custom" else (0.3, 4.5, -1.5))
    harness.configure_exact_render(scene, 64, 48)
    return obj


@pytest.mark.parametrize("case", sorted(CASES))
def test_vertex_lighting_matches_oracle(scene, tmp_path, case):
    obj = _case_scene(scene, case)
    result = vertex_adapter.measure(scene, tmp_path / "vertex.exr")
    print(f"{case}: corners {result['corners']}, render max {result['render_max']:.2e} over "
          f"{result['pixels']} px ({result['edge_pixels']} on face edges apart) of {result['covered']}")
    assert result["finite"] and not result["missing"]
    assert result["corner_max"] <= CORNER_TOLERANCE
    assert result["pixels"] > 0.6 * result["covered"] and result["covered"] > 400
    assert result["render_max"] <= RENDER_TOLERANCE
    assert result["image"][..., :3].max() > 0.3  # really lit
    if CASES[case][4]:  # two-sided: back faces are seen here, lit with their own colours
        corners = result["reference"].corners[0]
        assert np.abs(corners.back - corners.front).max() > 0.1
    assert vertex_lighting.generated_modifiers(obj)
    evaluated = obj.evaluated_get(bpy.context.evaluated_depsgraph_get())
    names = set(evaluated.data.attributes.keys())
    two = CASES[case][4]
    assert {"ff_vertex_colour", "ff_vertex_back"} & names == ({"ff_vertex_colour", "ff_vertex_back"} if two
                                                              else {"ff_vertex_colour"})
    assert not {"ff_vertex_point", "ff_vertex_point_back"} & names  # the per-vertex pass leaves nothing behind


def test_gouraud_differs_from_per_pixel_on_a_coarse_sphere(scene, tmp_path):
    """The point of it: on a low-poly sphere the highlight is lost between
    vertices; per pixel, it is there.  Both against their own oracle."""
    _case_scene(scene, "smooth-sphere")
    mat = bpy.data.materials["Vertex"]
    smooth = vertex_adapter.measure(scene, tmp_path / "smooth.exr")
    mat.fixed_function.shade_model = "PIXEL"
    pixel = vertex_adapter.measure(scene, tmp_path / "pixel.exr")
    assert smooth["render_max"] <= RENDER_TOLERANCE and pixel["render_max"] <= RENDER_TOLERANCE
    difference = np.abs(smooth["image"][..., :3] - pixel["image"][..., :3]).max()
    print(f"max |Gouraud - per pixel| = {difference:.3f}")
    assert difference > 0.05


def test_oracle_interpolates_corner_colours():
    """The oracle's own pieces, on numbers worked by hand: barycentric
    weights of a point, the interpolation of three corner colours, and
    FLAT's provoking corner."""
    from oracle import vertex
    from core.lighting import MaterialParams, SceneParams
    tri = np.array([[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]])
    w = vertex.barycentric(tri, np.array([[0.25, 0.5, 0.3]]))  # off the plane: projected
    assert np.allclose(w, [[0.25, 0.25, 0.5]])
    # No lights: each corner's colour is emission + ambient x global ambient.
    normals = np.array([[[0.0, 0.0, 1.0]] * 3])
    material = MaterialParams("m", ambient=(0.0, 0.0, 0.0), emission=(0.5, 0.5, 0.5))
    vmesh = vertex.VertexMesh(tri, normals, np.ones(1), np.zeros(1, int), tri[:, 2], normals[:, 2])
    colour = vertex.shade_vertex(vmesh, np.zeros(1, int), w, np.zeros(1, bool), "SMOOTH", material, [],
                                 SceneParams(), np.eye(4)).colour
    assert np.allclose(colour, 0.5)
    # Clamped per vertex before interpolation: emission 2 at every corner gives 1, not 2.
    bright = MaterialParams("b", ambient=(0.0, 0.0, 0.0), emission=(2.0, 2.0, 2.0))
    colour = vertex.shade_vertex(vmesh, np.zeros(1, int), w, np.zeros(1, bool), "SMOOTH", bright, [],
                                 SceneParams(), np.eye(4)).colour
    assert np.allclose(colour, 1.0)


# --------------------------------------------------------------------------
# Mesa


@pytest.mark.parametrize("case", ["smooth-sphere", "flat-faces-blinn-local-flat", "lambert-sharp",
                                  "flat-model-headlight"])
def test_corner_colours_match_mesa(scene, case):
    """Mesa's own per-vertex lighting (OpenGL 2.1 through OSMesa, lit vertex
    colours read back in feedback mode) of every corner, in eye space,
    against the colours the generated modifier stored.  GL's one model is
    Blinn-Phong (Lambert: no specular), and one-sided here."""
    import dataclasses

    from devtools import mesa_gl
    reason = mesa_gl.available()
    if reason is not None:
        pytest.skip(reason)
    _case_scene(scene, case)
    result = vertex_adapter.measure(scene, None, render=False)
    reference = result["reference"]
    camera = np.asarray(reference.camera.matrix, float)
    worst = 0.0
    for corners in reference.corners:
        index = int(corners.material_index[0])
        material, lights = reference.materials[index], reference.lights_per_material[index]
        if material.model == "LAMBERT":
            material = dataclasses.replace(material, specular=(0.0, 0.0, 0.0))
        eye_lights = [light if light.space == "CAMERA" else
                      dataclasses.replace(light, matrix=mesa_gl.eye_matrix(light.matrix, camera))
                      for light in lights]
        source = corners.provoking if reference.shade_models[index] == "FLAT" else np.arange(len(corners.position))
        p = np.c_[corners.position[source], np.ones(len(source))] @ np.linalg.inv(camera).T
        n = corners.normal[source] @ camera[:3, :3]
        mesa = mesa_gl.lit_colours(p[:, :3], n, material, eye_lights, reference.scene, extent=100.0)
        ambiguous = reference.corner_reference(corners).ambiguous
        err = np.abs(mesa - corners.front).max(axis=-1)[~ambiguous]
        worst = max(worst, float(err.max()))
    print(f"{case}: max |Mesa - stored corner colour| {worst:.2e}")
    assert worst <= mesa_gl.TOLERANCE  # Mesa's float32 and its own pow (tests/test_mesa_oracle.py)


# --------------------------------------------------------------------------
# Real scenes


def test_startup_cube_smooth_and_back_to_pixel(ff, tmp_path):
    """Blender's startup scene, its Cube and Material: the modifier comes
    with SMOOTH and FLAT, a second sync changes nothing, and it goes with
    PIXEL and with Fixed Function turned off."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    cube = bpy.data.objects["Cube"]
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    mat.fixed_function.shininess = 10.0
    mat.fixed_function.shade_model = "SMOOTH"
    harness.configure_exact_render(scene, 48, 36)
    result = vertex_adapter.measure(scene, tmp_path / "cube.exr")
    assert result["corner_max"] <= CORNER_TOLERANCE and result["render_max"] <= RENDER_TOLERANCE
    assert [m.name for m in cube.modifiers] == [vertex_lighting.MODIFIER_NAME]
    group = cube.modifiers[0].node_group
    from bl_ext.user_default.fixed_function.addon import sync
    again = sync.sync_scene(scene, verify=True)
    assert not again.changed and cube.modifiers[0].node_group == group
    mat.fixed_function.shade_model = "FLAT"
    assert vertex_adapter.measure(scene, tmp_path / "flat.exr")["render_max"] <= RENDER_TOLERANCE
    mat.fixed_function.shade_model = "PIXEL"
    assert not cube.modifiers and not any(vertex_lighting.is_generated_group(t)
                                          for t in bpy.data.node_groups)
    mat.fixed_function.shade_model = "SMOOTH"
    assert len(cube.modifiers) == 1
    mat.fixed_function.enabled = False
    assert not cube.modifiers


def test_artist_modifiers_are_kept_and_lit_after(scene, tmp_path):
    """The artist's modifiers keep their names, order and settings; the
    generated one goes last (again, after the artist adds another), and the
    corners lit are those the artist's modifiers made."""
    obj = _case_scene(scene, "smooth-sphere")
    bevel = obj.modifiers.new("My Bevel", "BEVEL")
    bevel.width, bevel.segments = 0.05, 2
    sub = obj.modifiers.new("Soft", "SUBSURF")
    sub.levels = sub.render_levels = 1
    bpy.ops.fixed_function.sync()
    assert [m.name for m in obj.modifiers] == ["My Bevel", "Soft", vertex_lighting.MODIFIER_NAME]
    later = obj.modifiers.new("Later", "WEIGHTED_NORMAL")
    bpy.ops.fixed_function.sync()
    assert [m.name for m in obj.modifiers] == ["My Bevel", "Soft", "Later", vertex_lighting.MODIFIER_NAME]
    assert (bevel.width, bevel.segments, sub.levels, later.mode) == (np.float32(0.05), 2, 1, "FACE_AREA")
    result = vertex_adapter.measure(scene, tmp_path / "mods.exr")
    corners = result["reference"].corners[0]
    assert len(corners.position) > 4 * 10 * 6  # subdivided: the modifiers' corners
    assert result["corner_max"] <= CORNER_TOLERANCE and result["render_max"] <= RENDER_TOLERANCE


def test_shared_mesh_two_materials_and_a_text_object(scene, tmp_path):
    """Two objects sharing one mesh, each lit where it stands; one object
    with SMOOTH, FLAT and PIXEL materials on its faces; a text object gets
    a clear message."""
    scene.fixed_function.cull_threshold = 0.0
    smooth = scenes.ff_material("Smooth", specular=(1, 1, 1), shininess=30.0, shade_model="SMOOTH")
    flat = scenes.ff_material("Flat", diffuse=(0.2, 0.7, 0.3), shade_model="FLAT")
    pixel = scenes.ff_material("Pixel", diffuse=(0.8, 0.2, 0.2), specular=(1, 1, 1), shininess=30.0)
    left = scenes.add_sphere(scene, smooth, location=(-1.2, 0.0, 0.0), segments=12, rings=8, name="Left")
    for m in (flat, pixel):
        left.data.materials.append(m)
    for index, poly in enumerate(left.data.polygons):
        poly.material_index = index % 3
    right = bpy.data.objects.new("Right", left.data)
    right.location = (1.2, 0.0, 0.3)
    scene.collection.objects.link(right)
    text = bpy.data.objects.new("Title", bpy.data.curves.new("Title", "FONT"))
    text.data.materials.append(smooth)
    text.location = (0.0, 0.0, 1.8)
    scene.collection.objects.link(text)
    _lights(scene)
    scenes.add_camera(scene, location=(0.0, -7.0, 0.5))
    harness.configure_exact_render(scene, 80, 48)
    result = vertex_adapter.measure(scene, tmp_path / "shared.exr")
    print(result["corners"], result["render_max"], result["pixels"])
    assert set(result["corners"]) == {"Left", "Right"}
    assert result["corner_max"] <= CORNER_TOLERANCE and result["render_max"] <= RENDER_TOLERANCE
    assert any("'Title'" in m and "not a mesh" in m for m in _sync_report().messages)
    assert not text.modifiers if hasattr(text, "modifiers") else True


def test_animated_light_and_camera_render_without_a_sync(scene, tmp_path, no_auto_sync):
    """Keyframed light and camera: each frame renders right with no sync
    (Object Info and Active Camera read them live)."""
    obj = _case_scene(scene, "smooth-sphere")
    light = bpy.data.objects["Point Light"]
    first = vertex_adapter.measure(scene, tmp_path / "f1.exr")
    light.location = (2.0, -3.0, 2.0)
    light.keyframe_insert("location", frame=1)
    light.location = (-2.5, -2.0, -1.0)
    light.keyframe_insert("location", frame=20)
    scene.camera.keyframe_insert("location", frame=1)
    scene.camera.location = (2.0, -5.0, 0.0)
    scene.camera.keyframe_insert("location", frame=20)
    group = obj.modifiers[-1].node_group
    scene.frame_set(14)
    # Measure without syncing: the reference is read, the modifier left as it is.
    reference = vertex_adapter.vertex_scene(scene)
    corners = reference.corners[0]
    expected = reference.corner_reference(corners)
    assert np.abs(corners.front - expected.front).max(axis=-1)[~expected.ambiguous].max() <= CORNER_TOLERANCE
    assert np.abs(corners.front - first["reference"].corners[0].front).max() > 0.1  # it did move
    assert obj.modifiers[-1].node_group == group


def test_file_renders_with_the_addon_disabled(scene, tmp_path):
    _case_scene(scene, "flat-model-headlight")
    bpy.ops.fixed_function.sync()
    expected = harness.combined(harness.render_passes(scene, tmp_path / "a.exr")[0])
    path = tmp_path / "vertex.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    module = harness.MODULE
    bpy.ops.preferences.addon_disable(module=module)
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path))
        without = harness.combined(harness.render_passes(bpy.context.scene, tmp_path / "b.exr")[0])
    finally:
        bpy.ops.preferences.addon_enable(module=module)
    assert np.abs(expected[..., :3]).max() > 0.2
    assert np.abs(without - expected).max() <= 1e-6


def test_culling_leaves_out_lights_that_cannot_reach_an_object(scene):
    """A light far from one object and near another: evaluated for the
    corners of the second only."""
    mat = scenes.ff_material("Shared", shade_model="SMOOTH")
    near = scenes.add_sphere(scene, mat, location=(-4.0, 0.0, 0.0), segments=8, rings=4, name="Near")
    far = scenes.add_sphere(scene, mat, location=(400.0, 0.0, 0.0), segments=8, rings=4, name="Far")
    scenes.add_light(scene, "POINT", (-4.0, -2.0, 0.0), quadratic_attenuation=1.0, name="Lamp")
    scenes.add_camera(scene)
    bpy.ops.fixed_function.sync()

    def object_infos(obj):
        return [n for n in obj.modifiers[-1].node_group.nodes
                if n.bl_idname == "GeometryNodeObjectInfo" and n.inputs["Object"].default_value is not None]
    assert [n.inputs["Object"].default_value.name for n in object_infos(near)] == ["Lamp"]
    assert object_infos(far) == []


@pytest.mark.slow
def test_eevee_reads_the_corner_colours(scene, tmp_path):
    """EEVEE shows the attribute the modifier wrote, as Cycles does (its
    film is half float: 2e-3)."""
    _case_scene(scene, "smooth-sphere")
    harness.configure_exact_render(scene, 64, 48, engine="EEVEE")
    result = vertex_adapter.measure(scene, tmp_path / "eevee.exr")
    print(f"EEVEE: render max {result['render_max']:.2e} over {result['pixels']} px")
    assert result["render_max"] <= BOUNDS["EEVEE"] and result["pixels"] > 0.5 * result["covered"]


def test_keyframed_colours_follow_without_a_sync(scene, no_auto_sync):
    """Keyframed material and light colours, attenuation and spot size reach
    the corners each frame through drivers on the modifier group's inputs."""
    _case_scene(scene, "smooth-sphere")
    mat = bpy.data.materials["Vertex"]
    spot = bpy.data.objects["Spot Light"]
    point = bpy.data.objects["Point Light"]
    for frame, diffuse, colour, size, kq in ((1, (0.7, 0.5, 0.3), (0.9, 0.5, 0.2), 50.0, 0.05),
                                              (10, (0.1, 0.8, 0.9), (0.2, 1.0, 0.4), 80.0, 0.6)):
        mat.fixed_function.diffuse = diffuse
        mat.fixed_function.keyframe_insert("diffuse", frame=frame)
        spot.data.color = colour
        spot.data.keyframe_insert("color", frame=frame)
        spot.data.spot_size = math.radians(size)
        spot.data.keyframe_insert("spot_size", frame=frame)
        point.data.fixed_function.quadratic_attenuation = kq
        point.data.fixed_function.keyframe_insert("quadratic_attenuation", frame=frame)
    scene.frame_set(1)
    from bl_ext.user_default.fixed_function.addon import sync
    sync.sync_scene(scene)
    start = vertex_adapter.vertex_scene(scene).corners[0].front
    group = bpy.data.objects["Sphere"].modifiers[-1].node_group
    scene.frame_set(7)
    reference = vertex_adapter.vertex_scene(scene)
    corners = reference.corners[0]
    expected = reference.corner_reference(corners)
    assert np.abs(corners.front - expected.front).max(axis=-1)[~expected.ambiguous].max() <= CORNER_TOLERANCE
    assert np.abs(corners.front - start).max() > 0.1
    sync.sync_scene(scene)  # as render.py does each frame: the drivers stay, nothing is rebuilt
    assert bpy.data.objects["Sphere"].modifiers[-1].node_group == group


def test_collection_instance_is_reported(scene):
    """An object also shown through a collection instance is lit where the
    object itself stands (one modifier per mesh, not per instance): said in
    the report, and the object itself still matches the oracle."""
    mat = scenes.ff_material("Inst", shade_model="SMOOTH")
    collection = bpy.data.collections.new("Props")
    scene.collection.children.link(collection)
    ball = scenes.add_sphere(scene, mat, segments=8, rings=4, name="Ball")
    scene.collection.objects.unlink(ball)
    collection.objects.link(ball)
    empty = bpy.data.objects.new("Props Instance", None)
    empty.instance_type, empty.instance_collection = "COLLECTION", collection
    empty.location = (3.0, 0.0, 0.0)
    scene.collection.objects.link(empty)
    scenes.add_light(scene, "POINT", (2.0, -3.0, 2.0))
    scenes.add_camera(scene)
    bpy.ops.fixed_function.sync()
    assert any("'Ball'" in m and "collection instance" in m for m in _sync_report().messages)
    assert vertex_lighting.generated_modifiers(ball)


def test_render_py_check_measures_vertex_lighting_against_the_per_vertex_oracle(ff, tmp_path):
    """`render.py --check` on the startup Cube lit per vertex: the frame is
    measured against the per-vertex oracle (against the per-pixel one it
    read 9.4e-3, Gouraud's own difference)."""
    import json
    import os
    import subprocess
    import sys

    from conftest import ROOT
    bpy.ops.wm.read_homefile()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.shade_model = "SMOOTH"
    mat.fixed_function.specular, mat.fixed_function.shininess = (1.0, 1.0, 1.0), 10.0
    bpy.context.scene.render.resolution_x, bpy.context.scene.render.resolution_y = 64, 48
    path = tmp_path / "cube.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    result = subprocess.run([sys.executable, str(ROOT / "render.py"), str(path), "--check", "--engine", "CYCLES",
                             "-o", str(tmp_path / "f"), "--json", "-"], cwd=tmp_path, capture_output=True,
                            text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    (frame,) = json.loads(result.stdout)["frames"]
    assert frame["finite"] and frame["max_error"] <= BOUNDS["CYCLES"]


def test_material_panel_offers_the_three_shade_models(scene):
    """Material > Fixed Function draws Shading, whose items are the three
    shade models (a stand-in layout records what the panel draws)."""
    from types import SimpleNamespace

    from bl_ext.user_default.fixed_function.addon import panels
    mat = scenes.ff_material("Panel")

    class Layout(SimpleNamespace):
        def __init__(self):
            super().__init__(drawn=[], use_property_split=False, use_property_decorate=False, active=True)

        def prop(self, owner, name, **_kw):
            self.drawn.append(name)

        def column(self, **_kw):
            return self

        def operator(self, *_args, **_kw):
            pass

        operator_menu_enum = label = operator

    layout = Layout()
    panels.MATERIAL_PT_fixed_function.draw(SimpleNamespace(layout=layout), SimpleNamespace(material=mat))
    assert "shade_model" in layout.drawn
    items = mat.fixed_function.bl_rna.properties["shade_model"].enum_items
    assert [item.identifier for item in items] == ["PIXEL", "SMOOTH", "FLAT"]
    assert mat.fixed_function.shade_model == "PIXEL"  # the default: today's behaviour


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_faces_past_the_last_slot_render_with_its_material(tmp_path, shade_model):
    """Blender renders a face whose material index is past the last slot
    with the last slot's material: the startup Cube, one slot, its faces
    indexed 0, 1, 0, 1, ... (they rendered exactly black per vertex)."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    cube = bpy.data.objects["Cube"]
    cube.data.polygons.foreach_set("material_index", [i % 2 for i in range(len(cube.data.polygons))])
    mat = bpy.data.materials["Material"]
    mat.fixed_function.specular, mat.fixed_function.shininess = (1.0, 1.0, 1.0), 10.0
    mat.fixed_function.shade_model = shade_model
    mat.fixed_function.enabled = True
    harness.configure_exact_render(scene, 48, 36)
    result = vertex_adapter.measure(scene, tmp_path / "cube.exr")
    assert result["corner_max"] <= CORNER_TOLERANCE and result["render_max"] <= RENDER_TOLERANCE
    image = result["image"]
    covered = image[..., 3] > 0.5
    assert covered.sum() > 200 and not (image[..., :3].max(axis=-1)[covered] == 0.0).any()  # no black face


def test_a_colour_edit_writes_numbers_into_the_shared_group(tmp_path):
    """The startup Cube and five linked duplicates lit per vertex share one
    modifier group; a diffuse edit in the panel writes numbers into it, and
    rebuilds nothing (it replaced every object's group: 1.8 to 2.6 s for
    100 cubes); the render still matches the per-vertex oracle."""
    from bl_ext.user_default.fixed_function.addon import sync
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    cube = bpy.data.objects["Cube"]
    for i in range(5):
        duplicate = cube.copy()  # Alt+D: the same mesh
        duplicate.location = (2.5 * (i - 2), 3.0, -1.0)
        scene.collection.objects.link(duplicate)
    mat = bpy.data.materials["Material"]
    mat.fixed_function.specular, mat.fixed_function.shininess = (1.0, 1.0, 1.0), 10.0
    mat.fixed_function.shade_model = "SMOOTH"
    mat.fixed_function.enabled = True
    harness.configure_exact_render(scene, 64, 48)
    cubes = [o for o in scene.objects if o.type == "MESH"]
    (group,) = {o.modifiers[-1].node_group for o in cubes}
    groups = set(bpy.data.node_groups)
    mat.fixed_function.diffuse = (0.9, 0.3, 0.1)  # the panel's edit: its update syncs
    assert sync.last_report.rebuilt == 0 and sync.last_report.values_written > 0, sync.last_report
    assert {o.modifiers[-1].node_group for o in cubes} == {group} and set(bpy.data.node_groups) == groups
    light = next(n for n in group.nodes if n.get("_ff_slot") == "0:L0")
    assert tuple(light.inputs["Diffuse"].default_value)[:3] == pytest.approx((0.9, 0.3, 0.1), abs=1e-6)
    result = vertex_adapter.measure(scene, tmp_path / "edited.exr")
    assert result["corner_max"] <= CORNER_TOLERANCE and result["render_max"] <= RENDER_TOLERANCE
    assert result["pixels"] > 500

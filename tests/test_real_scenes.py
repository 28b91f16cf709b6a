"""The files artists really have: Blender's own startup scene and default
names, any names at all, the artist's own nodes, visibility as Blender
renders it, shared materials, animation rendered with no sync, and failures
reported rather than raised."""

import math

import bpy
import numpy as np
import pytest

from devtools import harness, scenes
from devtools.scenes import startup
from devtools.compare import BOUNDS, add_geometry_aovs, aov_surface

PKG = "bl_ext.user_default.fixed_function"


def _sync_module():
    from bl_ext.user_default.fixed_function.addon import sync
    return sync


def _tags():
    from bl_ext.user_default.fixed_function.nodes import tags
    return tags


def orphans() -> list[str]:
    tags = _tags()
    return [t.name for t in bpy.data.node_groups if tags.tag_of(t) and t.users == 0]


def light_groups() -> list:
    tags = _tags()
    return [t for t in bpy.data.node_groups if (tags.tag_of(t) or "").startswith("light:")]


def _light_count(mat) -> int:
    from bl_ext.user_default.fixed_function.nodes.material import light_node_count
    return light_node_count(mat)


def _snapshot(mat):
    from bl_ext.user_default.fixed_function.nodes.material import is_generated
    tree = mat.node_tree
    nodes = {n.name: (n.bl_idname, tuple(n.location), n.label, n.parent.name if n.parent else None,
                      tuple(tuple(s.default_value) if hasattr(s.default_value, "__len__") else s.default_value
                            for s in n.inputs if hasattr(s, "default_value")),
                      getattr(n, "is_active_output", None))
             for n in tree.nodes if not is_generated(n) and not n.name.startswith("AOV ")}
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in tree.links if not is_generated(l.from_node) and not is_generated(l.to_node))
    return nodes, links


# --------------------------------------------------------------------------
# 1. Identity by tag, never by name


def test_startup_scene_enable_and_switch_models(compare):
    """The first thing a new user does: "Material" on the startup Cube, lit
    by "Light".  Its per-light group used to collide with the shared
    signature group ("FF Light Point ..."), and the sync raised KeyError."""
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    mat.fixed_function.shininess = 20.0
    for model in ("LAMBERT", "PHONG", "BLINN_PHONG", "PHONG"):
        mat.fixed_function.model = model
        assert _sync_module().last_report.error is None, _sync_module().last_report.error
        result = compare(scene, raycast=False)
        assert result["covered"] > 100 and result["aov_max"] <= BOUNDS["CYCLES"], (model, result["aov_max"])
        assert _light_count(mat) == 1
    assert orphans() == []


NAMES = ["Light", "Light.001", "FF Light Point D", "FF L0", "Lumière ☀ 光", "x" * 250 + "A", "x" * 250 + "B"]


def test_any_names_through_renames_deletes_and_duplicates(compare):
    scene = startup()
    bpy.data.objects.remove(bpy.data.objects["Light"])
    bpy.data.node_groups.new("FF Light Point D", "ShaderNodeTree")  # an artist's group with "our" name
    mat = bpy.data.materials["Material"]
    mat.name = "FF Material"
    rng = np.random.default_rng(2)
    for name in NAMES:
        light = scenes.add_light(scene, "POINT", location=tuple(rng.uniform(-4, 4, 3) + (0, 0, 3)), name=name,
                                 color=tuple(rng.uniform(0.1, 0.5, 3)))
        assert light.name == name[:len(light.name)]
    mat.fixed_function.enabled = True
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"] and _light_count(mat) == len(NAMES)
    # names collide after truncation: every light still has groups of its own
    owners = {_tags().owner_of(t) for t in light_groups()}
    assert len(owners) == len(NAMES)

    for i, obj in enumerate([o for o in scene.objects if o.type == "LIGHT"]):
        obj.name = f"Light.{i:03d}" if i % 2 else obj.name + " renamed"
    mat.name = "Material"
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"] and _light_count(mat) == len(NAMES)

    bpy.data.objects.remove(next(o for o in scene.objects if o.type == "LIGHT"))
    duplicate_of = next(o for o in scene.objects if o.type == "LIGHT")
    duplicate = duplicate_of.copy()
    duplicate.data = duplicate_of.data.copy()
    duplicate.location = (-3.0, -3.0, 1.0)
    scene.collection.objects.link(duplicate)
    linked = duplicate_of.copy()  # Alt+D: shares the light data
    linked.location = (3.0, -3.0, 1.0)
    scene.collection.objects.link(linked)
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"] and _light_count(mat) == len(NAMES) + 1
    assert orphans() == []
    assert [n.name for n in bpy.data.node_groups["FF Light Point D"].nodes] == []  # the artist's, untouched


def test_33rd_light_leaves_no_orphaned_groups(scene, compare):
    """Past 32 lights the chain becomes sequential: other groups, and the
    32 earlier ones must not stay behind."""
    scenes.add_camera(scene)
    mat = scenes.ff_material("Material")
    scenes.add_sphere(scene, mat, segments=12, rings=6)
    harness.configure_exact_render(scene, 24, 24)
    for i in range(32):
        scenes.add_light(scene, "POINT", location=(math.cos(i) * 4, -3.0, math.sin(i) * 4), name="Light",
                         color=(0.03, 0.03, 0.03))
    bpy.ops.fixed_function.sync()
    assert len(light_groups()) == 32 and orphans() == []
    scenes.add_light(scene, "SUN", name="Light", color=(0.03, 0.03, 0.03))
    result = compare(scene, raycast=False)
    assert _light_count(mat) == 33 and len(light_groups()) == 33 and orphans() == []
    assert result["aov_max"] <= BOUNDS["CYCLES"]
    for obj in [o for o in scene.objects if o.type == "LIGHT"][:2]:
        bpy.data.objects.remove(obj)
    bpy.ops.fixed_function.sync()
    assert len(light_groups()) == 31 and orphans() == []


def test_append_and_link_from_another_file(tmp_path, compare):
    scene = startup()
    bpy.data.materials["Material"].fixed_function.enabled = True
    scenes.add_light(scene, "SPOT", location=(-2.0, -4.0, 3.0), name="Light.001", spot_size=math.radians(60))
    bpy.ops.fixed_function.sync()
    path = tmp_path / "source.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))

    scene = startup()  # its own Cube, Material and Light: every appended name collides
    with bpy.data.libraries.load(str(path), link=False) as (source, target):
        target.objects = ["Cube", "Light", "Light.001"]
    for obj in target.objects:
        scene.collection.objects.link(obj)
        if obj.type == "MESH":
            obj.location.x += 3.0
    appended = next(o for o in target.objects if o.type == "MESH").material_slots[0].material
    assert appended.name != "Material" and appended.fixed_function.enabled
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"]
    assert _light_count(appended) == 3  # the startup Light and the two appended
    assert orphans() == []

    scene = startup()
    bpy.data.objects.remove(bpy.data.objects["Light"])
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    with bpy.data.libraries.load(str(path), link=True) as (source, target):
        target.objects = ["Cube", "Light", "Light.001"]
    for obj in target.objects:
        scene.collection.objects.link(obj)
    report = _sync_module().sync_scene(scene)
    assert report.error is None and any("linked" in m for m in report.messages)
    linked = bpy.data.materials["Material", str(path)]
    assert linked.library is not None and _light_count(linked) == 2
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"]


def test_no_generated_group_is_left_unused(scene):
    """Switching models, deleting lights, turning the lighting off, deleting
    the material: each leaves no generated group behind."""
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    for model in ("PHONG", "BLINN_PHONG", "LAMBERT"):
        mat.fixed_function.model = model
        assert orphans() == [], model
    scenes.add_light(scene, "SPOT", name="Light.001")
    bpy.ops.fixed_function.sync()
    for obj in [o for o in scene.objects if o.type == "LIGHT"]:
        bpy.data.objects.remove(obj)
    bpy.ops.fixed_function.sync()
    assert orphans() == []
    scenes.add_light(scene, "POINT", name="Light")
    bpy.ops.fixed_function.sync()
    mat.fixed_function.enabled = False
    assert orphans() == [] and not [t for t in bpy.data.node_groups if _tags().tag_of(t)]
    mat.fixed_function.enabled = True
    bpy.data.materials.remove(mat)
    bpy.ops.fixed_function.sync()
    assert orphans() == []


def test_sync_repairs_damaged_generated_data(compare):
    """Deleting a generated group in the Outliner, emptying one, clearing a
    group node or unlinking the generated output: the next sync sees it."""
    from bl_ext.user_default.fixed_function.nodes.material import generated_nodes, light_nodes
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    mat.fixed_function.shininess = 30.0

    def signature_group():  # the shared group inside the light's own group
        return next(t for t in bpy.data.node_groups if (_tags().tag_of(t) or "").startswith("signature:"))

    damages = {
        "light group deleted": lambda: bpy.data.node_groups.remove(light_nodes(mat)[0].node_tree),
        "signature group emptied": lambda: signature_group().nodes.clear(),
        "group node cleared": lambda: setattr(light_nodes(mat)[0], "node_tree", None),
        "output unlinked": lambda: mat.node_tree.links.remove(next(
            l for l in mat.node_tree.links if l.to_node.bl_idname == "ShaderNodeOutputMaterial"
            and l.to_node in generated_nodes(mat.node_tree))),
    }
    assert compare(scene, raycast=False)["aov_max"] <= BOUNDS["CYCLES"]
    for name, damage in damages.items():
        damage()
        result = compare(scene, raycast=False)
        assert result["covered"] > 100 and result["aov_max"] <= BOUNDS["CYCLES"], name
    assert orphans() == []


def test_output_targets_changed_after_enabling_are_followed(compare):
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    tree = mat.node_tree
    tree.nodes["Material Output"].target = "EEVEE"
    own = tree.nodes.new("ShaderNodeOutputMaterial")
    own.target = "CYCLES"
    emission = tree.nodes.new("ShaderNodeEmission")
    tree.links.new(emission.outputs[0], own.inputs["Surface"])
    result = compare(scene, raycast=False)
    assert _tags().tag_of(tree.get_output_node("CYCLES")) == _tags().GENERATED
    assert result["aov_max"] <= BOUNDS["CYCLES"]


def test_a_copied_generated_node_in_another_material_is_the_artists(scene):
    """Ctrl+C / Ctrl+V copies a node's hidden tag: in a material the add-on
    does not manage, that node is the artist's and stays."""
    from bl_ext.user_default.fixed_function.nodes.material import light_nodes
    startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    source = light_nodes(mat)[0]
    other = scenes.new_material("Other")
    pasted = other.node_tree.nodes.new("ShaderNodeGroup")
    pasted.node_tree = source.node_tree
    for key in source.keys():
        pasted[key] = source[key]
    emission = other.node_tree.nodes.new("ShaderNodeEmission")
    other.node_tree.links.new(pasted.outputs[0], emission.inputs["Color"])
    other.node_tree.links.new(emission.outputs[0], other.node_tree.nodes["Material Output"].inputs["Surface"])
    bpy.data.objects["Cube"].data.materials.append(other)
    bpy.ops.fixed_function.sync()
    assert pasted.name in other.node_tree.nodes and pasted.outputs[0].is_linked


def test_warnings_stay_in_the_report_while_they_hold(tmp_path):
    scene = startup()
    bpy.data.materials["Material"].fixed_function.enabled = True
    path = tmp_path / "library.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    scene = startup()
    with bpy.data.libraries.load(str(path), link=True) as (source, target):
        target.objects = ["Cube"]
    scene.collection.objects.link(target.objects[0])
    for _ in range(2):  # the second sync finds nothing changed: the warning still holds
        bpy.ops.fixed_function.sync()
        assert any("linked" in m for m in _sync_module().last_report.messages)


# --------------------------------------------------------------------------
# 2. The artist's data is never touched


def test_artist_nodes_with_our_prefix_and_a_renamed_output_survive(scene):
    startup()
    mat = bpy.data.materials["Material"]
    tree = mat.node_tree
    math_node = tree.nodes.new("ShaderNodeMath")
    math_node.name = "FF my math"
    math_node.inputs[0].default_value = 0.37
    tree.links.new(math_node.outputs[0], tree.nodes["Principled BSDF"].inputs["Roughness"])
    frame = tree.nodes.new("NodeFrame")
    frame.name = "FF Frame"
    child = tree.nodes.new("ShaderNodeValue")
    child.name, child.parent = "FF Output", frame
    before = _snapshot(mat)
    for _ in range(2):
        mat.fixed_function.enabled = True
        assert "FF my math" in tree.nodes and tree.nodes["FF my math"].inputs[0].default_value == np.float32(0.37)
        mat.fixed_function.enabled = False
        assert _snapshot(mat) == before
    mat.fixed_function.enabled = True
    tree.nodes["Material Output"].name = "My Output"  # renamed while the lighting is on
    mat.fixed_function.model = "PHONG"  # a rebuild in between
    mat.fixed_function.enabled = False
    assert tree.nodes["My Output"].is_active_output
    assert not any(_tags().tag_of(n) for n in tree.nodes)


def test_a_failing_rebuild_keeps_the_working_tree(monkeypatch, compare):
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    before = compare(scene, raycast=False)
    nodes_before = sorted(n.name for n in mat.node_tree.nodes)
    groups_before = sorted(t.name for t in bpy.data.node_groups)
    from bl_ext.user_default.fixed_function.nodes import light_groups as module

    def broken(*args):
        raise RuntimeError("simulated failure")

    monkeypatch.setattr(module, "_build", broken)
    mat.fixed_function.specular = (1.0, 1.0, 1.0)  # a new signature: its group fails to build
    report = _sync_module().last_report
    assert report.error is not None and "simulated failure" in report.error
    assert sorted(n.name for n in mat.node_tree.nodes) == nodes_before
    assert sorted(t.name for t in bpy.data.node_groups) == groups_before
    with pytest.raises(RuntimeError, match="simulated failure"):  # the operator's error report
        bpy.ops.fixed_function.sync()
    image = harness.combined(harness.render_passes(scene, harness.Path(bpy.app.tempdir or "/tmp") / "kept.exr")[0])
    assert np.abs(image - before["image"]).max() <= 1e-6
    monkeypatch.undo()
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"] and _sync_module().last_report.error is None


# --------------------------------------------------------------------------
# 3. Visibility as Blender renders it


def _collection(scene, name, parent=None):
    coll = bpy.data.collections.new(name)
    (parent or scene.collection).children.link(coll)
    return coll


def _move_to(obj, coll):
    for c in obj.users_collection:
        c.objects.unlink(obj)
    coll.objects.link(obj)


def _unlit_startup():
    """The startup scene without its light, "Material" on with no ambient:
    every colour on the cube comes from the lights a test adds."""
    scene = startup()
    bpy.data.objects.remove(bpy.data.objects["Light"])
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.ambient = (0.0, 0.0, 0.0)
    return scene, mat


def test_excluded_and_render_hidden_collections_add_no_light(compare):
    """A blue sun, a red sun in a collection excluded from the view layer,
    a green point light two levels under a collection hidden from render,
    a yellow one hidden itself: the cube is lit blue only."""
    scene, mat = _unlit_startup()
    scenes.add_light(scene, "SUN", location=(3, -4, 5), color=(0.0, 0.0, 1.0), name="Blue")
    excluded = _collection(scene, "Excluded")
    _move_to(scenes.add_light(scene, "SUN", location=(3, -4, 5), color=(1.0, 0.0, 0.0), name="Red"), excluded)
    scene.view_layers[0].layer_collection.children["Excluded"].exclude = True
    hidden = _collection(scene, "Hidden")
    inner = _collection(scene, "Inner", hidden)
    _move_to(scenes.add_light(scene, "POINT", location=(2, -4, 3), color=(0.0, 1.0, 0.0), name="Green"), inner)
    hidden.hide_render = True
    scenes.add_light(scene, "POINT", location=(-2, -4, 3), color=(1.0, 1.0, 0.0), name="Yellow").hide_render = True
    result = compare(scene, raycast=False)
    lit = result["image"][..., :3][result["image"][..., 3] > 0]
    assert result["aov_max"] <= BOUNDS["CYCLES"] and _light_count(mat) == 1
    assert lit[:, 2].max() > 0.3 and lit[:, :2].max() == 0.0  # blue, and nothing else
    hidden.hide_render = False  # shown again: it counts again
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"] and _light_count(mat) == 2


def test_ray_visibility_of_a_light_is_followed(compare):
    """Cycles' ray visibility: a light seen by no diffuse or glossy ray
    lights nothing; without glossy rays it makes no highlight."""
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    mat.fixed_function.shininess = 10.0
    light = bpy.data.objects["Light"]
    lit = compare(scene, raycast=False)
    light.visible_glossy = False
    matte = compare(scene, raycast=False)
    light.visible_diffuse = False
    dark = compare(scene, raycast=False)
    assert max(r["aov_max"] for r in (lit, matte, dark)) <= BOUNDS["CYCLES"]
    assert _light_count(mat) == 0 and np.abs(lit["image"] - matte["image"]).max() > 0.01


def test_lights_and_materials_through_instances_and_geometry_nodes(compare):
    scene = startup(40)
    bpy.data.objects.remove(bpy.data.objects["Light"])
    lamps = bpy.data.collections.new("Lamps")  # not in the scene itself: only instanced
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.data.color = (0.6, 0.2, 0.1)
    lamp.location = (0.0, 0.0, 3.0)
    lamps.objects.link(lamp)
    lamps.instance_offset = (0.0, 0.0, 1.0)
    for i, x in enumerate((-3.0, 3.0)):
        empty = bpy.data.objects.new(f"Empty.{i:03d}", None)
        empty.instance_type, empty.instance_collection = "COLLECTION", lamps
        empty.location = (x, -3.0, 0.0)
        scene.collection.objects.link(empty)
    # Geometry Nodes: the cube gets "GN Mat" by Set Material, and a sun instanced on two points
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    sun.data.color = (0.1, 0.3, 0.5)
    sun.rotation_euler = (0.6, 0.3, 0.0)
    hidden = _collection(scene, "Sources")
    hidden.objects.link(sun)
    scene.view_layers[0].layer_collection.children["Sources"].exclude = True  # renders only as an instance
    gn_mat = scenes.ff_material("GN Mat", diffuse=(0.9, 0.9, 0.9))
    tree = bpy.data.node_groups.new("Set and Instance", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    n, links = tree.nodes, tree.links
    group_in, group_out = n.new("NodeGroupInput"), n.new("NodeGroupOutput")
    set_material = n.new("GeometryNodeSetMaterial")
    set_material.inputs["Material"].default_value = gn_mat
    join = n.new("GeometryNodeJoinGeometry")
    links.new(group_in.outputs[0], set_material.inputs["Geometry"])
    links.new(set_material.outputs[0], join.inputs[0])
    links.new(_instanced_on_two_points(tree, sun), join.inputs[0])
    links.new(join.outputs[0], group_out.inputs[0])
    bpy.data.objects["Cube"].modifiers.new("GN", "NODES").node_group = tree
    result = compare(scene, raycast=False)
    assert result["covered"] > 100 and result["aov_max"] <= BOUNDS["CYCLES"]
    assert _light_count(gn_mat) == 4  # two collection instances of Lamp, two Geometry Nodes instances of Sun
    lit = result["image"][..., :3][result["image"][..., 3] > 0]
    assert lit.max() > 0.2


def test_lights_through_instancers_whose_names_read_alike_are_two_lights(compare):
    """Identity by pointer: a lamp instanced by "A / B", and the same lamp
    instanced by "B" inside a collection that "A" instances, are two
    lights, though both read "Lamp @ A / B"."""
    scene = startup(40)
    bpy.data.objects.remove(bpy.data.objects["Light"])
    lamps = bpy.data.collections.new("Lamps")
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.data.color, lamp.location = (0.6, 0.4, 0.2), (0.0, -3.0, 3.0)
    lamps.objects.link(lamp)
    inner = bpy.data.collections.new("Inner")
    for name, collection, owner, x in (("A / B", lamps, scene.collection, -2.0), ("B", lamps, inner, 2.0),
                                       ("A", inner, scene.collection, 0.0)):
        empty = bpy.data.objects.new(name, None)
        empty.instance_type, empty.instance_collection = "COLLECTION", collection
        empty.location = (x, 0.0, 0.0)
        owner.objects.link(empty)
    bpy.data.materials["Material"].fixed_function.enabled = True
    result = compare(scene, raycast=False)
    assert result["covered"] > 100 and result["aov_max"] <= 1e-4
    assert _light_count(bpy.data.materials["Material"]) == 2


def _instanced_on_two_points(tree, obj):
    """Nodes in a Geometry Nodes ``tree`` instancing ``obj`` on two points;
    their output socket."""
    n = tree.nodes
    points = n.new("GeometryNodeMeshLine")
    points.inputs["Count"].default_value = 2
    info = n.new("GeometryNodeObjectInfo")
    info.inputs["Object"].default_value = obj
    info.inputs["As Instance"].default_value = True
    on_points = n.new("GeometryNodeInstanceOnPoints")
    tree.links.new(points.outputs[0], on_points.inputs["Points"])
    tree.links.new(info.outputs["Geometry"], on_points.inputs["Instance"])
    return on_points.outputs[0]


def _light_scatter(scene, light):
    """A Geometry Nodes object instancing ``light`` on two points."""
    tree = bpy.data.node_groups.new("Scatter", "GeometryNodeTree")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    tree.links.new(_instanced_on_two_points(tree, light), tree.nodes.new("NodeGroupOutput").inputs[0])
    obj = bpy.data.objects.new("Scatter", bpy.data.meshes.new("Scatter"))
    obj.location = (2.0, -3.0, 1.0)
    scene.collection.objects.link(obj)
    modifier = obj.modifiers.new("GN", "NODES")
    modifier.node_group = tree
    return modifier


def test_a_light_instanced_where_the_transform_is_not_finite_is_left_out_and_said(compare):
    """A Geometry Nodes instance of a light placed by a NaN transform is left
    out with the line a light of its own gets, as the engine says it."""
    scene = startup(40)
    sun = bpy.data.objects.new("Sun", bpy.data.lights.new("Sun", "SUN"))
    _collection(scene, "Sources").objects.link(sun)
    scene.view_layers[0].layer_collection.children["Sources"].exclude = True  # renders only as an instance
    _light_scatter(scene, sun).id_data.location = (math.nan, 0.0, 0.0)
    bpy.data.materials["Material"].fixed_function.enabled = True
    report = _sync_module().sync_scene(scene)
    assert "Light 'Sun' has a non-finite transform: left out" in report.messages
    assert compare(scene, raycast=False)["aov_max"] <= 1e-4
    assert _light_count(bpy.data.materials["Material"]) == 1  # the startup Light alone


def test_geometry_nodes_count_as_rendered_not_as_shown():
    """A modifier shown in renders only instances lights that count; one
    shown in the viewport only does not (the viewport flags are put back)."""
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    source = _collection(scene, "Source")
    _move_to(bpy.data.objects["Light"], source)
    scene.view_layers[0].layer_collection.children["Source"].exclude = True
    modifier = _light_scatter(scene, bpy.data.objects["Light"])
    for viewport, render, count in ((False, True, 2), (True, False, 0), (True, True, 2)):
        modifier.show_viewport, modifier.show_render = viewport, render
        bpy.ops.fixed_function.sync()
        assert _light_count(mat) == count, (viewport, render)
        assert (modifier.show_viewport, modifier.show_render) == (viewport, render)


# --------------------------------------------------------------------------
# 4. Shared data


def test_a_material_shared_by_two_scenes_renders_each_with_its_own_lights(compare):
    scene_a, mat = _unlit_startup()
    scenes.add_light(scene_a, "SUN", location=(3, -4, 5), color=(0.0, 0.2, 1.0), name="Light")
    scene_b = bpy.data.scenes.new("Scene B")
    for obj in (bpy.data.objects["Cube"], bpy.data.objects["Camera"]):
        scene_b.collection.objects.link(obj)
    scene_b.camera = bpy.data.objects["Camera"]
    harness.configure_exact_render(scene_b, 32, 32)
    scene_b.fixed_function.global_ambient = (0.3, 0.0, 0.0)
    scenes.add_light(scene_b, "SUN", location=(-3, -4, 5), color=(1.0, 0.2, 0.0), name="Light")
    scenes.add_light(scene_b, "POINT", location=(2, -3, 1), color=(0.0, 0.5, 0.0), name="Light.002")
    for first in (scene_a, scene_b):  # whichever scene synced last
        _sync_module().sync_scene(first)
        a = compare(scene_a, raycast=False)
        b = compare(scene_b, raycast=False)
        assert a["aov_max"] <= BOUNDS["CYCLES"] and b["aov_max"] <= BOUNDS["CYCLES"]
        lit_a = a["image"][..., :3][a["image"][..., 3] > 0]
        lit_b = b["image"][..., :3][b["image"][..., 3] > 0]
        assert lit_a[:, 0].max() == 0.0 and lit_a[:, 2].max() > 0.3  # scene A: its blue sun only
        assert lit_b[:, 2].max() == 0.0 and lit_b[:, 0].max() > 0.3  # scene B: red sun, green point
    assert _light_count(mat) == 3


def _render_layer(scene, layer, path):
    """Render one view layer alone; its passes and the oracle's shading of them."""
    import oracle
    from devtools import oracle_adapter
    for other in scene.view_layers:
        other.use = other == layer
    ref = oracle_adapter.oracle_scene(scene, layer=layer)
    add_geometry_aovs(scene, ref.blender_materials)
    passes, _ = harness.render_passes(scene, path)
    passes = {k: v for k, v in passes.items() if k.startswith(layer.name + ".")}
    image = harness.combined(passes)
    surface = aov_surface(passes, oracle)
    shaded = oracle.shade_surface(surface, ref.materials, ref.lights_per_material, ref.scene, ref.camera.matrix)
    use = surface.hit & ~shaded.ambiguous
    return image, float(np.abs(image[..., :3].reshape(-1, 3) - shaded.colour).max(axis=-1)[use].max())


def test_view_layers_each_render_their_own_lights(tmp_path):
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    key = _collection(scene, "Key")
    _move_to(scenes.add_light(scene, "SUN", location=(-3, -4, 2), color=(0.9, 0.8, 0.0), name="Key Light"), key)
    second = scene.view_layers.new("Without Key")
    second.layer_collection.children["Key"].exclude = True
    bpy.ops.fixed_function.sync()
    first_image, first_err = _render_layer(scene, scene.view_layers[0], tmp_path / "first.exr")
    second_image, second_err = _render_layer(scene, second, tmp_path / "second.exr")
    assert first_err <= BOUNDS["CYCLES"] and second_err <= BOUNDS["CYCLES"]
    assert np.abs(first_image - second_image).max() > 0.2  # the key light made a difference


# --------------------------------------------------------------------------
# 5. Animation without a sync


def _animate(scene):
    """Keyframes on frames 1 and 3 of everything the lighting reads."""
    mat = bpy.data.materials["Material"]
    ff = mat.fixed_function
    ff.enabled = True
    ff.specular = (0.0, 0.0, 0.0)  # zero on frame 1: the term must exist all the same
    light = bpy.data.objects["Light"]
    spot = scenes.add_light(scene, "SPOT", location=(-3.0, -4.0, 2.0), name="Light.001",
                            spot_size=math.radians(30))
    far = scenes.add_light(scene, "POINT", location=(0.0, -400.0, 0.0), name="Light.002",
                           quadratic_attenuation=1.0)  # out of reach on frame 1: culled if it were still
    for frame, (diffuse, specular, shininess, colour, size, exponent, quadratic, far_y) in {
            1: ((0.9, 0.2, 0.1), (0.0, 0.0, 0.0), 5.0, (1.0, 1.0, 1.0), 30.0, 0.0, 0.0, -400.0),
            3: ((0.1, 0.3, 0.9), (1.0, 1.0, 1.0), 40.0, (0.2, 1.0, 0.4), 80.0, 8.0, 0.2, -2.0)}.items():
        ff.diffuse, ff.specular, ff.shininess = diffuse, specular, shininess
        for path in ("diffuse", "specular", "shininess"):
            ff.keyframe_insert(path, frame=frame)
        light.data.color = colour
        light.data.keyframe_insert("color", frame=frame)
        light.location.z = 5.9 - frame
        light.keyframe_insert("location", frame=frame)
        spot.data.spot_size = math.radians(size)
        spot.data.keyframe_insert("spot_size", frame=frame)
        spot.data.fixed_function.spot_exponent = exponent
        spot.data.fixed_function.keyframe_insert("spot_exponent", frame=frame)
        light.data.fixed_function.quadratic_attenuation = quadratic
        light.data.fixed_function.keyframe_insert("quadratic_attenuation", frame=frame)
        far.location.y = far_y
        far.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 1, 3
    scene.frame_set(1)
    return mat


def test_animation_renders_every_frame_with_no_sync(animation_errors):
    """bpy.ops.render.render(animation=True), what `blender -b file -a`
    runs: every frame against the oracle at that frame."""
    scene = startup()
    mat = _animate(scene)
    bpy.ops.fixed_function.sync()
    assert _light_count(mat) == 3  # the far light moves close: animated lights are never culled
    trees = [m.node_tree for m in bpy.data.materials if m.node_tree] + list(bpy.data.node_groups)
    drivers = [fc.driver for tree in trees if tree.animation_data for fc in tree.animation_data.drivers]
    assert any(d.type == "SCRIPTED" for d in drivers)
    assert all(d.is_valid and (d.type == "AVERAGE" or d.is_simple_expression) for d in drivers)  # no Python
    errors, images = animation_errors(scene)
    assert max(errors) <= BOUNDS["CYCLES"], errors
    assert np.abs(images[0] - images[2]).max() > 0.3


def test_animated_instancers_and_visibility_with_no_sync(assert_frames_exact):
    """A collection instance whose empty moves, a light moving inside the
    instanced collection, and a light whose hide_render is keyframed."""
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    lamps = bpy.data.collections.new("Lamps")
    lamp = bpy.data.objects.new("Lamp", bpy.data.lights.new("Lamp", "POINT"))
    lamp.data.color = (0.7, 0.3, 0.1)
    lamps.objects.link(lamp)
    lamps.instance_offset = (0.5, 0.0, 0.0)
    empty = bpy.data.objects.new("Empty", None)
    empty.instance_type, empty.instance_collection = "COLLECTION", lamps
    scene.collection.objects.link(empty)
    blink = bpy.data.objects["Light"]
    for frame, x, z, hidden in ((1, -4.0, 1.0, False), (3, 4.0, 3.0, True)):
        empty.location = (x, -3.0, 0.0)
        empty.rotation_euler.z = x / 4.0
        empty.keyframe_insert("location", frame=frame)
        empty.keyframe_insert("rotation_euler", frame=frame)
        lamp.location.z = z
        lamp.keyframe_insert("location", frame=frame)
        blink.hide_render = hidden
        blink.keyframe_insert("hide_render", frame=frame)
    assert_frames_exact(scene)


def test_native_animation_renders_the_same_with_the_addon_disabled(tmp_path, render):
    """Keyframed light colour, spot size and a moving light are read by
    drivers from Blender's own properties: the saved file renders each
    frame the same without the add-on."""
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    light = bpy.data.objects["Light"]
    spot = scenes.add_light(scene, "SPOT", location=(-3.0, -4.0, 2.0), name="Light.001", spot_size=0.5)
    for frame, colour, z, size in ((1, (1.0, 1.0, 1.0), 5.9, 0.5), (3, (0.1, 0.9, 0.2), 1.0, 1.4)):
        light.data.color = colour
        light.data.keyframe_insert("color", frame=frame)
        light.location.z = z
        light.keyframe_insert("location", frame=frame)
        spot.data.spot_size = size
        spot.data.keyframe_insert("spot_size", frame=frame)
    scene.frame_set(1)
    bpy.ops.fixed_function.sync()
    scene.frame_set(3)
    expected = harness.combined(render(scene)[0])
    path = tmp_path / "animated.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.preferences.addon_disable(module=harness.MODULE)
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path))
        bpy.context.scene.frame_set(3)
        without = harness.combined(render(bpy.context.scene)[0])
    finally:
        bpy.ops.preferences.addon_enable(module=harness.MODULE)
    assert np.abs(without - expected).max() <= 1e-6


def test_keyframed_hide_render_added_after_enabling(assert_frames_exact):
    """Only the light's visibility is keyframed, after the tree was built:
    the light's group must gain its gate all the same."""
    scene = startup()
    bpy.data.materials["Material"].fixed_function.enabled = True
    light = bpy.data.objects["Light"]
    for frame, hidden in ((1, False), (3, True)):
        light.hide_render = hidden
        light.keyframe_insert("hide_render", frame=frame)
    assert_frames_exact(scene)


def test_editing_a_keyed_property_is_not_undone_by_the_sync():
    """Setting a keyframed setting syncs from its update callback; that
    sync must not evaluate the animation back over the new value before the
    artist keys it."""
    scene = startup()
    bpy.data.materials["Material"].fixed_function.enabled = True
    ff = scene.fixed_function
    ff.global_ambient = (0.0, 0.0, 0.0)
    ff.keyframe_insert("global_ambient", frame=1)
    ff.global_ambient = (1.0, 0.0, 0.0)
    assert tuple(ff.global_ambient) == (1.0, 0.0, 0.0)
    ff.keyframe_insert("global_ambient", frame=3)
    scene.frame_set(3)
    assert tuple(ff.global_ambient) == (1.0, 0.0, 0.0)


def test_what_the_lighting_cannot_follow_is_said():
    """A keyframed light type or ray visibility needs a sync per frame, and
    light linking is not followed at all: each is one line in the report."""
    startup()
    bpy.data.materials["Material"].fixed_function.enabled = True
    light = bpy.data.objects["Light"]
    light.data.keyframe_insert("type", frame=1)
    light.keyframe_insert("visible_glossy", frame=1)
    light.light_linking.receiver_collection = bpy.data.collections.new("Receivers")
    bpy.ops.fixed_function.sync()
    messages = " ".join(_sync_module().last_report.messages)
    assert "type animated" in messages and "ray visibility animated" in messages and "light linking" in messages


# --------------------------------------------------------------------------
# 6. Culling you cannot see


def test_default_culling_stays_within_half_an_8bit_step_at_black(scene, compare):
    from core.culling import DEFAULT_THRESHOLD as DEFAULT_CULL_THRESHOLD
    assert scene.fixed_function.cull_threshold == pytest.approx(DEFAULT_CULL_THRESHOLD)
    assert DEFAULT_CULL_THRESHOLD <= 0.5 / 255.0 / 12.92
    scenes.add_camera(scene)
    mat = scenes.ff_material("Material", ambient=(0.0, 0.0, 0.0))
    scene.fixed_function.global_ambient = (0.0, 0.0, 0.0)
    scenes.add_sphere(scene, mat, segments=24, rings=12)
    rng = np.random.default_rng(9)
    for _ in range(40):
        direction = rng.normal(0, 1, 3)
        direction /= np.linalg.norm(direction)
        scenes.add_light(scene, "POINT", location=tuple(direction * rng.uniform(3.0, 30.0)), name="Light",
                         color=(0.05, 0.05, 0.05), quadratic_attenuation=1.0)
    harness.configure_exact_render(scene, 40, 40)
    culled = compare(scene, raycast=False)
    kept = _light_count(mat)
    scene.fixed_function.cull_threshold = 0.0
    full = compare(scene, raycast=False)
    assert _light_count(mat) == 40 and kept < 40
    assert np.abs(culled["image"] - full["image"]).max() <= DEFAULT_CULL_THRESHOLD


# --------------------------------------------------------------------------
# 7. Failures are reported, never thrown into Blender


def test_nan_cull_threshold_and_broken_bookkeeping_are_tolerated(tmp_path, compare):
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    scene.fixed_function["cull_threshold"] = float("nan")
    result = compare(scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"] and _sync_module().last_report.error is None
    from bl_ext.user_default.fixed_function.nodes.material import generated_nodes
    tags = _tags()
    # Owners are looked up when written: a sync may rebuild the generated
    # nodes, and a node kept from before is freed memory.
    for owner, prop, value in ((lambda: mat, "_ff_key", 42), (lambda: mat, "_ff_values", [1, 2]),
                               (lambda: scene, "_ff_sync_digest", {"a": 1}),
                               (lambda: scene.view_layers[0], "_ff_gates", "junk"),
                               (lambda: generated_nodes(mat.node_tree)[0], tags.HOLDER, 3.5),
                               (lambda: light_groups()[0], tags.UID, 7)):
        owner()[prop] = value
        result = compare(scene, raycast=False)
        assert _sync_module().last_report.error is None, (prop, _sync_module().last_report.error)
        assert result["aov_max"] <= BOUNDS["CYCLES"], prop
    path = tmp_path / "nan.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    bpy.ops.wm.open_mainfile(filepath=str(path))
    result = compare(bpy.context.scene, raycast=False)
    assert result["aov_max"] <= BOUNDS["CYCLES"]


def test_update_callbacks_and_handlers_never_raise(monkeypatch):
    scene = startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    from bl_ext.user_default.fixed_function.nodes import material as material_tree

    def broken(*args):
        raise ValueError("simulated")

    monkeypatch.setattr(material_tree, "build", broken)
    mat.fixed_function.model = "PHONG"                        # an update callback
    bpy.data.objects["Light"].data.type = "SPOT"               # the depsgraph handler
    scene.fixed_function.two_sided = True
    assert "simulated" in _sync_module().last_report.error
    assert material_tree.has_generated(mat)


def test_a_preset_syncs_once(monkeypatch):
    startup()
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    sync = _sync_module()
    calls = []
    original = sync._sync
    monkeypatch.setattr(sync, "_sync", lambda *a: calls.append(a) or original(*a))
    from bl_ext.user_default.fixed_function.addon import material_setup
    material_setup.apply_preset(mat, "gold")
    assert len(calls) == 1 and tuple(mat.fixed_function.diffuse) == pytest.approx((0.75164, 0.60648, 0.22648))


# --------------------------------------------------------------------------
# 9. Layout: the bpy-free parts import no bpy


def test_core_imports_no_blender():
    import ast
    root = harness.ROOT / "core"
    for path in root.rglob("*.py"):
        tree = ast.parse(path.read_text())
        names = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                 for alias in node.names}
        names |= {(node.module or "").split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        assert not names & {"bpy", "mathutils", "bmesh"}, path


def test_the_startup_lights_groups_have_names_of_their_own():
    """Blender's default light name ("Light") made the light's own group
    "FF Light Point D", the shared signature group's name, which Blender
    then suffixed ("FF Light Point D.001"): two groups that read as one
    and its copy.  Names are for display only; each reads as what it is."""
    startup()
    bpy.data.materials["Material"].fixed_function.enabled = True
    bpy.ops.fixed_function.sync()
    names = sorted(g.name for g in bpy.data.node_groups)
    assert names == ["FF Light Point D", "FF Light: Point D"], names
    assert not any(name[-4:-3] == "." and name[-3:].isdigit() for name in names)

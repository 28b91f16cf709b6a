"""Skip what the scene doesn't need: the state key and the node counts it
leads to, and a second sync that touches nothing."""

import math

import bpy

from devtools import harness, scenes
from devtools.compare import BOUNDS


def _generated(mat):
    """Generated nodes, with every node inside the groups they use."""
    from bl_ext.user_default.fixed_function.nodes.material import is_generated

    def expand(nodes):
        for n in nodes:
            yield n
            if n.bl_idname == "ShaderNodeGroup" and n.node_tree is not None:
                yield from expand(n.node_tree.nodes)

    return list(expand([n for n in mat.node_tree.nodes if is_generated(n)]))


def _light(mat, index=0):
    """The signature group inside a light's node ("FF Light Point Spot Att A D S-Blinn"), or ''."""
    node = mat.node_tree.nodes.get(f"FF L{index}")
    return node.node_tree.nodes["Lighting"].node_tree.name if node is not None else ""


def _setup(scene, **material):
    mat = scenes.ff_material("M", **material)
    scenes.sphere_scene(scene, mat, None, size=8, segments=8, rings=4)
    return mat


def test_key_is_pure_and_drops_unused_terms(ff):
    from core.lighting import LightParams, MaterialParams, SceneParams, material_key
    scene = SceneParams()
    sun = LightParams("sun", kind="DIRECTIONAL")
    point = LightParams("p", kind="POINT", quadratic_attenuation=1.0)
    dark = LightParams("dark", kind="POINT", diffuse=(0, 0, 0), specular=(0, 0, 0))
    shiny = MaterialParams("m", specular=(1, 1, 1))
    matte = MaterialParams("m", specular=(0, 0, 0))
    key = material_key(shiny, [sun, point, dark], scene)
    assert [lk.name for lk in key.lights] == ["sun", "p"]  # 'dark' adds nothing
    assert key.lights[0].attenuation is False and key.lights[1].attenuation is True
    assert key.needs_view and key.model == "BLINN_PHONG"
    matte_key = material_key(matte, [sun], scene)
    assert not matte_key.needs_view and matte_key.model == "LAMBERT" and not matte_key.lights[0].specular
    assert material_key(matte, [sun], SceneParams(global_ambient=(0, 0, 0))).base is False  # ka * ga = 0
    glowing = MaterialParams("m", emission=(0.1, 0, 0))
    assert material_key(glowing, [sun], SceneParams(global_ambient=(0, 0, 0))).base is True
    no_base = MaterialParams("m", ambient=(0, 0, 0))
    assert material_key(no_base, [], SceneParams()).base is False


def test_node_count_drops_with_unused_features(scene):
    mat = _setup(scene, specular=(1.0, 1.0, 1.0), shininess=10.0)
    spot = scenes.add_light(scene, "SPOT", quadratic_attenuation=0.1, ambient=(0.1, 0.1, 0.1),
                            spot_size=math.radians(40))
    bpy.ops.fixed_function.sync()
    full = len(_generated(mat))
    assert _light(mat) == "FF Light Point Spot Att A D S-Blinn"

    mat.fixed_function.specular = (0.0, 0.0, 0.0)
    no_spec = len(_generated(mat))
    assert no_spec < full and _light(mat) == "FF Light Point Spot Att A D"
    assert "FF View" not in {n.name for n in _generated(mat)}

    spot.data.type = "POINT"
    bpy.ops.fixed_function.sync()
    assert _light(mat) == "FF Light Point Att A D"
    spot.data.fixed_function.quadratic_attenuation = 0.0
    assert _light(mat) == "FF Light Point A D"
    spot.data.fixed_function.ambient = (0.0, 0.0, 0.0)
    assert _light(mat) == "FF Light Point D"
    spot.data.type = "SUN"
    bpy.ops.fixed_function.sync()
    assert _light(mat) == "FF Light Sun D"
    minimal = len(_generated(mat))
    assert minimal < no_spec < full

    mat.fixed_function.model = "LAMBERT"
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    assert _light(mat) == "FF Light Sun D"


def test_second_sync_changes_nothing(scene):
    from bl_ext.user_default.fixed_function.addon import sync
    mat = _setup(scene, specular=(1.0, 1.0, 1.0), shininess=10.0)
    for kind in ("SUN", "POINT", "SPOT"):
        scenes.add_light(scene, kind, quadratic_attenuation=0.1)
    first = sync.sync_scene(scene)
    second = sync.sync_scene(scene)
    assert not second.changed, second
    names = [n.name for n in mat.node_tree.nodes]
    assert sync.sync_scene(scene).rebuilt == 0 and [n.name for n in mat.node_tree.nodes] == names
    assert first is not second


def test_an_unchanged_file_syncs_through_its_digest_alone(monkeypatch):
    """A sync that finds its inputs as the last one left them returns from
    the digest, touching no material (7 ms for 100 materials), also on
    Blender's startup scene, whose sync reports no line at all."""
    from bl_ext.user_default.fixed_function.addon import sync
    bpy.ops.wm.read_homefile()
    bpy.data.materials["Material"].fixed_function.enabled = True
    assert sync.sync_scene(bpy.context.scene).messages == []

    def not_again(*_args, **_kwargs):
        raise AssertionError("an unchanged file was synced material by material")

    monkeypatch.setattr(sync.drivers, "material_numbers", not_again)
    report = sync.sync_scene(bpy.context.scene)
    assert report.error is None and not report.changed, report


def test_value_change_updates_without_rebuild(scene):
    from bl_ext.user_default.fixed_function.addon import sync
    mat = _setup(scene)
    scenes.add_light(scene, "POINT")
    sync.sync_scene(scene)
    light = mat.node_tree.nodes["FF L0"]
    mat.fixed_function["diffuse"] = (0.1, 0.2, 0.3)  # no update callback: next sync writes it
    report = sync.sync_scene(scene)
    assert report.rebuilt == 0 and report.values_written == 1
    assert tuple(round(v, 6) for v in light.inputs["Diffuse"].default_value[:3]) == (0.1, 0.2, 0.3)
    assert mat.node_tree.nodes["FF L0"] == light


def test_each_light_has_one_group_shared_by_all_materials(scene):
    mats = []
    scenes.add_camera(scene)
    for i in range(3):
        mat = scenes.ff_material(f"M{i}")
        scenes.add_sphere(scene, mat, location=(i * 2.5, 0, 0), segments=8, rings=4, name=f"S{i}")
        mats.append(mat)
    scenes.add_light(scene, "POINT")
    bpy.ops.fixed_function.sync()
    groups = {m.node_tree.nodes["FF L0"].node_tree for m in mats}
    assert len(groups) == 1
    (group,) = groups
    assert len(group.animation_data.drivers) == 6
    assert all(not fc.driver.use_self and fc.driver.type == "AVERAGE" for fc in group.animation_data.drivers)
    # adding a light builds its own group; the first light's group stays
    from bl_ext.user_default.fixed_function.addon import sync
    scenes.add_light(scene, "SUN", name="Second")
    report = sync.sync_scene(scene)
    assert report.rebuilt == 3
    assert {m.node_tree.nodes["FF L0"].node_tree for m in mats} == {group} or \
        {m.node_tree.nodes["FF L1"].node_tree for m in mats} == {group}


def test_everything_on_tree_renders_the_same_image_with_more_nodes(scene, compare):
    mat = _setup(scene, specular=(0.0, 0.0, 0.0))
    scenes.add_light(scene, "SUN")
    scenes.add_light(scene, "POINT", diffuse=(0.0, 0.0, 0.0), specular=(0.0, 0.0, 0.0))  # adds nothing
    harness.configure_exact_render(scene, 24, 24)
    special = compare(scene, raycast=False)
    special_nodes = len(_generated(mat))
    scene.fixed_function.specialize = False
    generic = compare(scene, raycast=False)
    assert len(_generated(mat)) >= 1.5 * special_nodes
    assert _light(mat, 0) == "FF Light Point Att A D S-Blinn" and _light(mat, 1) == "FF Light Sun A D S-Blinn"
    assert generic["aov_max"] <= BOUNDS["CYCLES"]
    assert abs(generic["image"] - special["image"]).max() <= 1e-6

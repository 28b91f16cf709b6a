"""Turning fixed-function lighting on never destroys the artist's nodes;
turning it off gives the original output back exactly; files save, reload
and still render with the add-on disabled."""

import bpy
import numpy as np

from devtools import harness, scenes

MODULE = harness.MODULE


def _artist_material():
    mat = scenes.new_material("Artist")
    tree = mat.node_tree
    bsdf = tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.9, 0.1, 0.2, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.33
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.name = "My Noise"
    tree.links.new(noise.outputs["Fac"], bsdf.inputs["Metallic"])
    second = tree.nodes.new("ShaderNodeOutputMaterial")
    second.name = "Cycles Output"
    second.target = "CYCLES"
    return mat


def _generated(node):
    from bl_ext.user_default.fixed_function.nodes.material import is_generated
    return is_generated(node)


def _snapshot(mat):
    tree = mat.node_tree
    nodes = {}
    for n in tree.nodes:
        if _generated(n):
            continue
        values = tuple(tuple(s.default_value) if hasattr(s.default_value, "__len__") else s.default_value
                       for s in n.inputs if hasattr(s, "default_value"))
        nodes[n.name] = (n.bl_idname, tuple(n.location), values,
                         getattr(n, "is_active_output", None), getattr(n, "target", None))
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier)
                   for l in tree.links if not _generated(l.from_node))
    return nodes, links


def _scene_with(scene, mat):
    scenes.sphere_scene(scene, mat)


def test_enable_keeps_artist_nodes_and_disable_restores_them(scene):
    mat = _artist_material()
    _scene_with(scene, mat)
    original = _snapshot(mat)
    mat.fixed_function.enabled = True
    for engine in ("CYCLES", "EEVEE"):  # the artist's Cycles-only output does not win
        assert mat.node_tree.get_output_node(engine).name.startswith("FF Output")
    enabled_nodes, enabled_links = _snapshot(mat)
    assert set(enabled_nodes) == set(original[0]) and enabled_links == original[1]
    assert {k: v[:3] for k, v in enabled_nodes.items()} == {k: v[:3] for k, v in original[0].items()}
    mat.fixed_function.enabled = False
    assert _snapshot(mat) == original
    assert not any(map(_generated, mat.node_tree.nodes))
    for _ in range(3):  # toggling repeatedly is just as safe
        mat.fixed_function.enabled = True
        mat.fixed_function.enabled = False
    assert _snapshot(mat) == original


def test_save_reload_and_render_with_addon_disabled(scene, render, tmp_path):
    mat = _artist_material()
    _scene_with(scene, mat)
    mat.fixed_function.enabled = True
    mat.fixed_function.diffuse = (0.3, 0.6, 0.9)
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    mat.fixed_function.shininess = 12.0
    scene.objects["Point Light"].data.fixed_function.quadratic_attenuation = 0.05
    bpy.ops.fixed_function.sync()
    original = _snapshot(mat)
    generated = sorted(n.name for n in mat.node_tree.nodes if _generated(n))
    expected = harness.combined(render(scene)[0])
    path = tmp_path / "saved.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))

    bpy.ops.wm.read_homefile(use_empty=True)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    mat = bpy.data.materials["Artist"]
    assert mat.fixed_function.enabled and tuple(mat.fixed_function.diffuse) == tuple(np.float32([0.3, 0.6, 0.9]))
    assert sorted(n.name for n in mat.node_tree.nodes if _generated(n)) == generated
    assert _snapshot(mat) == original
    assert not bpy.ops.fixed_function.sync.poll() or not __import__(
        "bl_ext.user_default.fixed_function.addon.sync", fromlist=["x"]).sync_scene(bpy.context.scene).changed
    reloaded = harness.combined(render(bpy.context.scene)[0])
    assert np.abs(reloaded - expected).max() <= 1e-6

    bpy.ops.preferences.addon_disable(module=MODULE)
    try:
        bpy.ops.wm.open_mainfile(filepath=str(path))
        without = harness.combined(render(bpy.context.scene)[0])
        assert np.abs(without - expected).max() <= 1e-6
        assert np.abs(expected[..., :3]).max() > 0.2  # really lit, not black
    finally:
        bpy.ops.preferences.addon_enable(module=MODULE)
    bpy.ops.wm.open_mainfile(filepath=str(path))
    mat = bpy.data.materials["Artist"]
    mat.fixed_function.enabled = False
    assert _snapshot(mat)[1] == original[1]
    assert mat.node_tree.nodes["Material Output"].is_active_output


def test_separate_engine_outputs_are_reported_not_hidden(scene):
    """With its own Cycles and EEVEE outputs a material can be taken over for
    one engine only (one active output per tree): the panel is told which."""
    from bl_ext.user_default.fixed_function.nodes.material import shadowed_engines
    mat = _artist_material()  # has an ALL and a CYCLES output
    eevee = mat.node_tree.nodes.new("ShaderNodeOutputMaterial")
    eevee.name, eevee.target = "EEVEE Output", "EEVEE"
    _scene_with(scene, mat)
    original = _snapshot(mat)
    mat.fixed_function.enabled = True
    assert mat.node_tree.get_output_node("CYCLES").name.startswith("FF Output")
    assert shadowed_engines(mat) == ["EEVEE"]
    mat.fixed_function.enabled = False
    assert _snapshot(mat) == original and shadowed_engines(mat) == []


def test_a_blended_material_is_drawn_opaque_while_lit_and_gets_its_method_back():
    """GL's surfaces are opaque with blending off: EEVEE's Blended render
    method (the glTF importer's for alpha-blended assets) draws without
    depth or render passes, so a lit material renders Dithered; the
    startup Material gets Blended back when the lighting is turned off."""
    bpy.ops.wm.read_homefile()
    mat = bpy.data.materials["Material"]
    mat.surface_render_method = "BLENDED"
    mat.fixed_function.enabled = True
    bpy.ops.fixed_function.sync()
    assert mat.surface_render_method == "DITHERED"
    mat.fixed_function.diffuse = (0.3, 0.6, 0.9)  # values written, or a rebuild: the artist's method stays kept
    mat.fixed_function.model = "LAMBERT"
    assert mat.surface_render_method == "DITHERED"
    mat.fixed_function.enabled = False
    assert mat.surface_render_method == "BLENDED"


def test_a_new_material_enabled_renders_its_lighting_and_disabled_renders_as_before(scene, compare):
    """``materials.new`` as a script or an old file makes it: Blender 4.5
    gives it no node tree (``use_nodes`` off) until asked.  Enabled, it gets
    one and renders its lighting as the oracle does; disabled, ``use_nodes``
    is as it was (5.x: every material has its tree, and nothing changes)."""
    from bl_ext.user_default.fixed_function.addon import compat
    from devtools.compare import BOUNDS
    mat = bpy.data.materials.new("Plain")
    had_tree = mat.node_tree is not None
    _scene_with(scene, mat)
    mat.fixed_function.diffuse = (0.2, 0.7, 0.4)
    mat.fixed_function.enabled = True
    assert mat.node_tree is not None
    assert mat.node_tree.get_output_node("CYCLES").name.startswith("FF Output")
    result = compare(scene)
    assert result["covered"] > 50 and result["aov_max"] <= BOUNDS["CYCLES"], result["aov_max"]
    mat.fixed_function.enabled = False
    assert compat.USE_NODES_SET_PROP not in mat
    assert not any(map(_generated, mat.node_tree.nodes))
    if compat.BLENDER_4:
        assert not had_tree and not mat.use_nodes
    else:
        assert had_tree

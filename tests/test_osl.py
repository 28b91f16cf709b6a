"""The OSL backend: one generated shader per material for Cycles on the CPU
with Open Shading Language, beside the node tree (EEVEE, GPU)."""

import math

import bpy
import pytest

from devtools import harness, scenes
from devtools.compare import BOUNDS


def _osl_scene(scene, **material):
    scenes.add_camera(scene)
    mat = scenes.ff_material("M", **material)
    scenes.add_sphere(scene, mat, segments=16, rings=8)
    harness.configure_exact_render(scene, 24, 24)
    scene.cycles.shading_system = True
    return mat


def _script(mat):
    from bl_ext.user_default.fixed_function.nodes import material as material_tree, osl
    found = [n for n in material_tree.generated_nodes(mat.node_tree) if n.get("_ff_slot") == osl.SCRIPT_HOLDER]
    return found[0] if found else None


def _texts():
    from bl_ext.user_default.fixed_function.nodes import osl
    return [t for t in bpy.data.texts if osl.TEXT_TAG in t]


def test_the_shader_holds_only_what_the_key_needs(ff):
    from core.lighting import LightParams, MaterialParams, SceneParams, material_key
    from core.plan import material_program
    from bl_ext.user_default.fixed_function.nodes import osl
    sun = LightParams("sun", kind="DIRECTIONAL")
    spot = LightParams("spot", kind="SPOT", quadratic_attenuation=1.0, spot_cutoff=0.5)
    matte = material_key(MaterialParams("m"), [sun], SceneParams())
    text = osl.source(material_program(matte, gated=(False,))).partition("shader fixed_function(")[2]
    assert "pow" not in text and "transform(" not in text and "length(" not in text and "L0_To_Light" in text
    shiny = material_key(MaterialParams("m", specular=(1, 1, 1), model="PHONG"), [sun, spot], SceneParams())
    text = osl.source(material_program(shiny, gated=(False, True))).partition("shader fixed_function(")[2]
    assert text.count("reflect(") == 1  # the mirrored view, shared by both lights
    assert "L1_Cos_Cutoff" in text and "L1_Gate" in text and "L0_Gate" not in text
    assert "L0_Quadratic" not in text and "L1_Quadratic" in text and "clamp" in text


def test_osl_compiles_in_the_pypi_module_and_feeds_cycles_only(scene):
    """The bpy module's Cycles add-on cannot import oslquery by itself, and
    this process has the PyPI OpenImageIO: the shader still compiles."""
    import OpenImageIO
    assert "bpy" not in OpenImageIO.__file__  # the PyPI one stays the one imported
    mat = _osl_scene(scene, specular=(1.0, 1.0, 1.0), shininess=20.0)
    scenes.add_light(scene, "SPOT", spot_size=math.radians(50), quadratic_attenuation=0.1)
    bpy.ops.fixed_function.sync()
    script = _script(mat)
    assert script is not None and "Lit" in script.outputs and "L0_Light_Position" in script.inputs
    assert script.inputs["L0_Light_Position"].links  # fed by the light's driven group
    tree = mat.node_tree
    assert tree.get_output_node("CYCLES").inputs["Surface"].links[0].from_node == script
    eevee = tree.get_output_node("EEVEE").inputs["Surface"].links[0].from_node
    assert eevee.bl_idname == "ShaderNodeEmission"  # EEVEE keeps the node tree
    scene.cycles.shading_system = False
    bpy.ops.fixed_function.sync()
    assert _script(mat) is None and _texts() == []  # SVM: node tree only, the generated text gone


def test_generated_text_is_removed_but_an_artists_text_stays(scene):
    mat = _osl_scene(scene)
    scenes.add_light(scene, "POINT")
    own = bpy.data.texts.new("FF Lighting.osl")  # the artist's, with the generated one's name
    own.write("shader mine() {}\n")
    bpy.ops.fixed_function.sync()
    assert len(_texts()) == 1 and _script(mat).script != own
    mat.fixed_function.enabled = False
    bpy.ops.fixed_function.sync()
    assert _texts() == [] and own.name in bpy.data.texts and own.as_string() == "shader mine() {}\n"


def test_driven_numbers_follow_the_animation_with_no_sync(scene, compare, backend):
    """Keyframed colours reach the OSL shader through the same drivers as the tree."""
    from bl_ext.user_default.fixed_function.addon import handlers
    from devtools.compare import add_geometry_aovs, aov_errors, render_with_points
    from devtools import oracle_adapter
    import oracle
    mat = _osl_scene(scene, specular=(1.0, 1.0, 1.0), shininess=10.0)
    scene.cycles.shading_system = backend == "osl"
    light = scenes.add_light(scene, "POINT", quadratic_attenuation=0.2)
    for frame, value in ((1, 0.1), (10, 0.9)):
        mat.fixed_function.diffuse = (value, 0.5, 0.2)
        mat.fixed_function.keyframe_insert("diffuse", frame=frame)
        light.data.color = (1.0, value, 0.5)
        light.data.keyframe_insert("color", frame=frame)
    scene.frame_set(1)
    assert compare(scene, raycast=False)["aov_max"] <= BOUNDS["CYCLES"]
    assert backend == "svm" or _script(mat) is not None
    bpy.app.handlers.depsgraph_update_post.remove(handlers.on_depsgraph_update)
    try:
        scene.frame_set(7)
        reference = oracle_adapter.oracle_scene(scene)
        add_geometry_aovs(scene, reference.blender_materials)
        passes, image, _ = render_with_points(scene, harness.Path(bpy.app.tempdir or "/tmp") / "osl_anim.exr")
    finally:
        bpy.app.handlers.depsgraph_update_post.append(handlers.on_depsgraph_update)
    errors = aov_errors(image, passes, reference, oracle)
    assert errors["covered"] > 50 and errors["aov_max"] <= BOUNDS["CYCLES"], errors


def test_a_shared_material_renders_svm_where_a_scene_does_not_use_osl(scene):
    mat = _osl_scene(scene)
    scenes.add_light(scene, "POINT")
    other = bpy.data.scenes.new("Other")
    other.render.engine = "CYCLES"
    scenes.add_sphere(other, mat, name="Other Sphere")
    bpy.ops.fixed_function.sync()
    assert _script(mat) is None  # SVM renders a Script node black: node tree only
    bpy.data.scenes.remove(other)
    bpy.ops.fixed_function.sync()
    assert _script(mat) is not None


def test_the_panel_rule_picks_osl_for_many_lights_at_high_resolution(scene):
    from bl_ext.user_default.fixed_function.addon import shading
    _osl_scene(scene)
    scene.cycles.shading_system = False
    for i in range(8):
        scenes.add_light(scene, "POINT", name=f"L{i}", location=(3.0 * math.cos(i), 3.0 * math.sin(i), 2.0))
    scene.fixed_function.cull_threshold = 0.0
    bpy.ops.fixed_function.sync()
    assert shading.choose(scene) == "SVM"  # 24 x 24: OSL's start-up cost is not repaid
    scene.render.resolution_x = scene.render.resolution_y = 512
    assert shading.choose(scene) == "OSL" and scene.cycles.shading_system
    assert "OSL" in shading.advice(scene)
    scene.cycles.device = "GPU"
    assert shading.choose(scene) == "SVM"


def test_a_material_too_big_for_one_shader_keeps_the_tree_and_says_why(scene, monkeypatch, compare, backend):
    """5.2.3's Cycles aborts on a Script node of more than 128 parameters,
    and OSL's compile in every render grows faster than the shader."""
    from bl_ext.user_default.fixed_function.nodes import osl
    if backend == "svm":
        pytest.skip("an OSL case")
    mat = _osl_scene(scene)
    for i in range(3):
        scenes.add_light(scene, "POINT", name=f"L{i}", location=(3.0 * math.cos(i), -3.0, 3.0 * math.sin(i)))
    monkeypatch.setattr(osl, "MAX_LIGHTS", 2)
    result = compare(scene, raycast=False)
    assert _script(mat) is None and "3 lights" in mat[osl.NODE_TREE_ONLY]
    assert result["aov_max"] <= BOUNDS["CYCLES"]
    monkeypatch.setattr(osl, "MAX_LIGHTS", 160)
    mat.fixed_function.diffuse = (0.5, 0.5, 0.5)  # an edit syncs
    assert _script(mat) is not None and osl.NODE_TREE_ONLY not in mat

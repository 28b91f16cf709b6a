"""The fragment's alpha that the alpha test reads (OpenGL 2.1 table 3.22
and section 2.14.3): the diffuse alpha, glColor's under GL_COLOR_MATERIAL,
through the texture environment with the texture's alpha (MODULATE and ADD
Af At, REPLACE At, DECAL Af).  In the plan against GL's rule written out
here, and in Cycles and the render engine against the oracle, whose rays go
on past each discarded fragment."""

import itertools

import bpy
import numpy as np
import pytest

from devtools import harness, scenes
from devtools.compare import BOUNDS

MODES = ("NONE", "MODULATE", "REPLACE", "DECAL", "ADD")


def gl_alpha(mode, color_material, material_alpha, current_alpha, texture_alpha):
    """GL's fragment alpha, written out here (not the code under test)."""
    af = current_alpha if color_material in ("DIFFUSE", "AMBIENT_AND_DIFFUSE") else material_alpha
    return {"MODULATE": af * texture_alpha, "ADD": af * texture_alpha, "REPLACE": texture_alpha}.get(mode, af)


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("color_material", ["NONE", "DIFFUSE", "AMBIENT_AND_DIFFUSE", "AMBIENT"])
def test_the_plan_tests_the_fragments_alpha(mode, color_material):
    from core.lighting import MaterialParams, SceneParams, material_key
    from core.plan import FRAGMENT, evaluate_outputs, material_program, number_input, numbers
    from core.sockets import S
    values = (0.0, 0.3, 0.5, 1.0)
    points = np.array(list(itertools.product(values, values, values)))  # material, current, texture
    for material_alpha in values:
        material = MaterialParams("M", alpha=material_alpha, alpha_test="GEQUAL", alpha_reference=0.3,
                                  texture_mode=mode, color_material=color_material)
        key = material_key(material, [], SceneParams())
        for stage in ("shade", FRAGMENT):
            program = (material_program(key) if stage == "shade" else material_program(key, FRAGMENT)).program
            inputs = {number_input(*k): v for k, v in numbers(key, material, [], SceneParams()).items()}
            n = len(points)
            inputs.update({S.POSITION: np.zeros((n, 3)), S.CURRENT_COLOR: np.ones((n, 3)),
                           S.VERTEX_COLOR: np.ones((n, 3)), S.TEXTURE_COLOR: np.ones((n, 3)),
                           S.CURRENT_ALPHA: points[:, 1], S.TEXTURE_ALPHA: points[:, 2]})
            passed = np.broadcast_to(np.asarray(evaluate_outputs(program, inputs)[S.PASS], float).reshape(-1), n)
            expected = [gl_alpha(mode, color_material, material_alpha, c, t) >= 0.3 for _m, c, t in points]
            assert list(passed == 1.0) == expected, (mode, color_material, material_alpha, stage)


def alpha_plane_scene(scene, mode, color_material, size=48, shade_model="PIXEL"):
    """A red plane seen from above, its colour attribute's alpha running 0
    to 1 left to right and (with a texture) an 8 x 8 texture of random
    alpha, over a green plane that always passes: where the red one is
    discarded, the green one shows."""
    scenes.add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), lens=50)
    front_material = scenes.ff_material("Front", diffuse=(0.8, 0.2, 0.1), ambient=(0.2, 0.1, 0.1),
                                        alpha=0.9, alpha_test="GEQUAL", alpha_reference=0.45,
                                        texture_mode=mode, color_material=color_material)
    back = scenes.ff_material("Back", diffuse=(0.1, 0.7, 0.2))
    for material in (front_material, back):  # a sun on a flat plane: per vertex lights it as per pixel
        material.fixed_function.shade_model = shade_model
    front = scenes.add_plane(scene, front_material, location=(0.0, 0.0, 0.5), size=2.0, name="Front")
    scenes.add_plane(scene, back, location=(0.0, 0.0, 0.0), size=4.0, name="Back")
    mesh = front.data
    colours = mesh.color_attributes.new("Col", "FLOAT_COLOR", "CORNER")
    uvs = mesh.uv_layers.new(name="UVMap")
    for loop in mesh.loops:
        x, y, _z = mesh.vertices[loop.vertex_index].co
        colours.data[loop.index].color = (1.0, 1.0, 1.0, (x + 1.0) / 2.0)
        uvs.data[loop.index].uv = ((x + 1.0) / 2.0, (y + 1.0) / 2.0)
    mesh.color_attributes.active_color = colours
    scenes.add_light(scene, "SUN", location=(1.0, -1.0, 4.0), name="Sun")
    harness.configure_exact_render(scene, size, size)
    bpy.ops.fixed_function.sync()
    if mode != "NONE":
        from bl_ext.user_default.fixed_function.nodes.texture import texture_node
        image = bpy.data.images.new("Tex", 8, 8, alpha=True, float_buffer=True)
        image.pixels.foreach_set(np.random.default_rng(3).uniform(0.0, 1.0, 256).astype(np.float32))
        tree = front_material.node_tree
        node = tree.nodes.new("ShaderNodeTexImage")
        node.image, node.interpolation = image, "Closest"
        target = texture_node(tree)
        tree.links.new(node.outputs["Color"], target.inputs["Texture Color"])
        tree.links.new(node.outputs["Alpha"], target.inputs["Texture Alpha"])
        bpy.ops.fixed_function.sync()
    return front_material


CASES = [("NONE", "DIFFUSE"), ("MODULATE", "NONE"), ("MODULATE", "AMBIENT_AND_DIFFUSE"), ("REPLACE", "DIFFUSE"),
         ("DECAL", "DIFFUSE"), ("ADD", "NONE")]


def _assert_against_oracle(scene, errors, image, passes, label, bound):
    """Within the renderer's bound on the interior, and the front plane
    shown on the oracle's pixels: the interior leaves out pixels whose depth is not
    the oracle's, so where the front plane shows is compared apart, by
    depth (the front plane is 5.5 from the camera, the back one 6)."""
    import oracle
    from devtools import engine_check, oracle_adapter
    reference = oracle_adapter.oracle_scene(scene)
    surface = oracle.cast_past_discarded(reference.mesh, reference.camera, np.array([[0.5, 0.5]]),
                                         reference.materials, lambda s: engine_check.texture_input(reference, s))
    front = reference.blender_materials.index(bpy.data.materials["Front"])
    expected = (surface.hit & (surface.material_index == front)).reshape(image.shape[:2])
    shown = (engine_check.depth_pass(passes) < 5.75) & (image[..., 3] > 0.5)
    differ = int((shown != expected).sum())
    print(f"{label}: max {errors['max']:.2e} over {errors['interior']} px; front plane on {int(shown.sum())} px, "
          f"{differ} px where the oracle shows the other plane")
    assert errors["finite"] and errors["interior"] > 300 and errors["max"] <= bound
    assert differ <= 2, differ  # on the discard's edge, where alpha is within rounding of the reference
    assert 50 < shown.sum() < 0.6 * 48 * 48  # some of the front plane discarded, some kept


PER_VERTEX = [("NONE", "DIFFUSE", "SMOOTH"), ("MODULATE", "AMBIENT_AND_DIFFUSE", "SMOOTH")]
ALL = [case + ("PIXEL",) for case in CASES] + PER_VERTEX


@pytest.mark.parametrize("mode, color_material, shade_model", ALL)
def test_engine_tests_the_fragments_alpha(ff, tmp_path, mode, color_material, shade_model):
    """Per vertex too: glColor's alpha interpolated from the corners (GL
    interpolates the lit colour's alpha, which is glColor's)."""
    from devtools import engine_check
    scene = harness.new_scene()
    alpha_plane_scene(scene, mode, color_material, shade_model=shade_model)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.oracle_errors(scene, image, passes)
    _assert_against_oracle(scene, errors, image, passes, f"engine {mode} {color_material} {shade_model}",
                           BOUNDS["FIXED_FUNCTION"])


@pytest.mark.parametrize("mode, color_material, shade_model", ALL)
def test_cycles_tests_the_fragments_alpha(scene, tmp_path, mode, color_material, shade_model):
    from devtools import engine_check
    alpha_plane_scene(scene, mode, color_material, shade_model=shade_model)
    scene.view_layers[0].use_pass_z = True  # the check's same-surface test reads the depth
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    image = harness.combined(passes)
    errors = engine_check.oracle_errors(scene, image, passes)
    _assert_against_oracle(scene, errors, image, passes, f"cycles {mode} {color_material} {shade_model}",
                           BOUNDS["CYCLES"])


def test_a_material_reading_no_alpha_gets_no_node_more(scene):
    """A textured, colour-tracking material without a test has the nodes it
    had; with one the alpha's few Math nodes join the test's."""
    from bl_ext.user_default.fixed_function.nodes import tags
    material = alpha_plane_scene(scene, "MODULATE", "DIFFUSE")
    material.fixed_function.alpha_test = "NONE"
    bpy.ops.fixed_function.sync()
    count = len(tags.generated_nodes(material.node_tree))
    material.fixed_function.alpha_test = "ALWAYS"
    bpy.ops.fixed_function.sync()
    assert len(tags.generated_nodes(material.node_tree)) == count
    material.fixed_function.alpha_test = "GEQUAL"
    bpy.ops.fixed_function.sync()
    # the test's 5 (test, Transparent BSDF, mix), glColor's alpha (its node and clamp) and the multiply-add
    assert len(tags.generated_nodes(material.node_tree)) == count + 5 + 3


def _png(path, pixels):
    """An RGBA PNG of ``pixels`` (H, W, 4) in [0, 255], top row first, by hand."""
    import struct
    import zlib
    height, width = pixels.shape[:2]
    raw = b"".join(b"\x00" + bytes(row.astype(np.uint8).ravel()) for row in pixels)

    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0))
                     + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))


def gltf_mask_plane(tmp_path, cutoff=0.4, factor=(1.0, 1.0, 1.0, 0.8)):
    """A glTF 2.0 file: a 2 x 2 plane (facing Blender's +Z) with alphaMode MASK at
    ``cutoff``, a base colour factor and a 4 x 4 texture whose alpha runs
    0 to 1 left to right, as an exporter writes it."""
    import base64
    import json
    _png(tmp_path / "ramp.png", np.stack(np.broadcast_arrays(
        200, 220, 240, np.tile(np.array([0, 85, 170, 255])[None, :], (4, 1))), axis=-1))
    # glTF is Y up: the importer turns (x, y, z) into Blender's (x, -z, y)
    positions = np.array([[-1, 0, 1], [1, 0, 1], [1, 0, -1], [-1, 0, -1]], np.float32)
    normals = np.tile(np.array([0, 1, 0], np.float32), (4, 1))
    uvs = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], np.float32)  # glTF's v runs down the image
    indices = np.array([0, 1, 2, 0, 2, 3], np.uint16)
    blob = positions.tobytes() + normals.tobytes() + uvs.tobytes() + indices.tobytes()
    views, offset = [], 0
    for part in (positions, normals, uvs, indices):
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": part.nbytes})
        offset += part.nbytes
    gltf = {
        "asset": {"version": "2.0"}, "scene": 0, "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0, "name": "Leaf"}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0, "NORMAL": 1, "TEXCOORD_0": 2}, "indices": 3,
                                    "material": 0}]}],
        "materials": [{"name": "Leaf", "alphaMode": "MASK", "alphaCutoff": cutoff,
                       "pbrMetallicRoughness": {"baseColorFactor": list(factor), "baseColorTexture": {"index": 0},
                                                "metallicFactor": 0.0, "roughnessFactor": 0.5}}],
        "textures": [{"source": 0, "sampler": 0}], "images": [{"uri": "ramp.png"}],
        "samplers": [{"magFilter": 9728, "minFilter": 9728}],
        "accessors": [{"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3",
                       "min": [-1, 0, -1], "max": [1, 0, 1]},
                      {"bufferView": 1, "componentType": 5126, "count": 4, "type": "VEC3"},
                      {"bufferView": 2, "componentType": 5126, "count": 4, "type": "VEC2"},
                      {"bufferView": 3, "componentType": 5123, "count": 6, "type": "SCALAR"}],
        "bufferViews": views,
        "buffers": [{"byteLength": len(blob),
                     "uri": "data:application/octet-stream;base64," + base64.b64encode(blob).decode()}]}
    path = tmp_path / "leaf.gltf"
    path.write_text(json.dumps(gltf))
    return path


def test_convert_principled_brings_over_gltfs_alpha_mask(scene, tmp_path):
    """Blender's own glTF importer makes MASK as Math nodes under
    Principled's Alpha: From Principled BSDF gives the Alpha Test Greater or
    Equal at the cutoff, the factor's alpha as the material's Alpha and the
    texture's alpha through Modulate, and the leaf renders cut out as GL
    cuts it (0.8 At >= 0.4: the texels of alpha 170 and 255 kept) in Cycles,
    against the oracle."""
    from devtools import engine_check
    assert bpy.ops.import_scene.gltf(filepath=str(gltf_mask_plane(tmp_path))) == {"FINISHED"}
    leaf = bpy.data.objects["Leaf"]
    material = leaf.active_material
    leaf.location = (0.0, 0.0, 0.5)
    scenes.add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), lens=50)
    scenes.add_plane(scene, scenes.ff_material("Back", diffuse=(0.1, 0.7, 0.2)), size=4.0, name="Back")
    scenes.add_light(scene, "SUN", location=(1.0, -1.0, 4.0), name="Sun")
    harness.configure_exact_render(scene, 48, 48)
    with bpy.context.temp_override(material=material, scene=scene):
        assert bpy.ops.fixed_function.apply_preset(preset="CONVERT_PRINCIPLED") == {"FINISHED"}
    ff = material.fixed_function
    assert (ff.alpha_test, round(ff.alpha_reference, 6), round(ff.alpha, 6), ff.texture_mode) == \
        ("GEQUAL", 0.4, 0.8, "MODULATE")
    bpy.ops.fixed_function.sync()
    scene.view_layers[0].use_pass_z = True
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    image = harness.combined(passes)
    errors = engine_check.oracle_errors(scene, image, passes)
    shown = (engine_check.depth_pass(passes) < 5.75) & (image[..., 3] > 0.5)
    columns = np.flatnonzero(shown.any(axis=0))
    print(f"glTF MASK: max {errors['max']:.2e} over {errors['interior']} px, leaf on {int(shown.sum())} px, "
          f"columns {columns.min()}..{columns.max()}")
    assert errors["finite"] and errors["interior"] > 300 and errors["max"] <= BOUNDS["CYCLES"]
    assert 0.4 * 24 * 24 < shown.sum() < 0.6 * 24 * 24 and columns.min() >= 23  # the right half: At 2/3 and 1
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")  # the render engine
    errors = engine_check.oracle_errors(scene, image, passes)
    shown_engine = (engine_check.depth_pass(passes) < 5.75) & (image[..., 3] > 0.5)
    differ = int((shown_engine != shown).sum())
    print(f"engine: max {errors['max']:.2e} over {errors['interior']} px, {differ} px differ")
    assert errors["max"] <= BOUNDS["FIXED_FUNCTION"] and np.array_equal(shown_engine, shown)


def test_keyframed_reference_with_glcolors_alpha_renders_with_no_sync(scene, tmp_path, no_auto_sync):
    """The reference keyframed where the test reads glColor's alpha (the
    material's Alpha is no number of the tree then): frame 1 keeps the
    right half of the front plane, frame 3 (reference above every alpha)
    discards all of it, with one sync on frame 1."""
    material = alpha_plane_scene(scene, "NONE", "DIFFUSE")
    for frame, reference in ((1, 0.45), (3, 1.0)):
        material.fixed_function.alpha_reference = reference
        material.fixed_function.keyframe_insert("alpha_reference", frame=frame)
    material.fixed_function.keyframe_insert("alpha", frame=1)
    scene.frame_set(1)
    bpy.ops.fixed_function.sync()
    shown = []
    scene.view_layers[0].use_pass_z = True
    for frame in (1, 3):
        scene.frame_set(frame)
        passes, _seconds = harness.render_passes(scene, tmp_path / f"f{frame}.exr")
        from devtools import engine_check
        shown.append(int((engine_check.depth_pass(passes) < 5.75).sum()))
    assert shown[0] == 312 and shown[1] == 0, shown


def _converted_gltf_blend_leaf(scene, tmp_path, factor=(1.0, 1.0, 1.0, 0.8)):
    """``gltf_mask_plane`` as alphaMode BLEND, imported by Blender's glTF
    importer over a back plane under a sun, converted by From Principled
    BSDF (its material, before the conversion's sync)."""
    import json
    path = gltf_mask_plane(tmp_path, factor=factor)
    gltf = json.loads(path.read_text())
    gltf["materials"][0]["alphaMode"] = "BLEND"
    del gltf["materials"][0]["alphaCutoff"]
    path.write_text(json.dumps(gltf))
    assert bpy.ops.import_scene.gltf(filepath=str(path)) == {"FINISHED"}
    leaf = bpy.data.objects["Leaf"]
    material = leaf.active_material
    assert material.surface_render_method == "BLENDED"
    leaf.location = (0.0, 0.0, 0.5)
    scenes.add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), lens=50)
    scenes.add_plane(scene, scenes.ff_material("Back", diffuse=(0.1, 0.7, 0.2)), size=4.0, name="Back")
    scenes.add_light(scene, "SUN", location=(1.0, -1.0, 4.0), name="Sun")
    harness.configure_exact_render(scene, 48, 48)
    return material


def _cycles_against_the_composite(scene, tmp_path) -> tuple[float, int]:
    """Cycles' frame against the oracle's composite with the texture's
    alpha (``oracle.composite`` at the pixel centres): the max error and
    how many interior pixels it is over."""
    import oracle
    from devtools import compare, engine_check, oracle_adapter
    passes, _seconds = harness.render_passes(scene, tmp_path / "cycles.exr")
    image = harness.combined(passes)
    reference = oracle_adapter.oracle_scene(scene)
    camera = reference.camera
    colour, hit, ambiguous = oracle.composite(reference.mesh, camera, np.array([[0.5, 0.5]]), reference.materials,
                                              reference.lights_per_material, reference.scene,
                                              lambda s: engine_check.texture_input(reference, s))
    ref = colour.reshape(camera.height, camera.width, 3)
    interior = compare.interior_mask(hit.reshape(camera.height, camera.width)) & \
        ~ambiguous.reshape(camera.height, camera.width)
    err = np.abs(image[..., :3] - ref).max(axis=-1)
    return float(err[interior].max()), int(interior.sum())


def test_convert_principled_brings_over_gltfs_alpha_blend(scene, tmp_path):
    """alphaMode BLEND: Blender's glTF importer links the texture's alpha
    times the factor into Alpha and sets the Blended render method; From
    Principled BSDF gives Blend Alpha on the same alpha, and Cycles draws
    the leaf over the back plane as GL's alpha blend, against the oracle
    (the ramp's four columns of texels)."""
    material = _converted_gltf_blend_leaf(scene, tmp_path)
    with bpy.context.temp_override(material=material, scene=scene):
        assert bpy.ops.fixed_function.apply_preset(preset="CONVERT_PRINCIPLED") == {"FINISHED"}
    ff = material.fixed_function
    assert (ff.blend, ff.alpha_test, round(ff.alpha, 6), ff.texture_mode) == ("ALPHA", "NONE", 0.8, "MODULATE")
    bpy.ops.fixed_function.sync()
    worst, interior = _cycles_against_the_composite(scene, tmp_path)
    print(f"glTF BLEND: max {worst:.2e} over {interior} px")
    assert worst <= BOUNDS["CYCLES"] and interior > 1000


def test_convert_principled_folds_gltfs_base_colour_factor_into_the_material(scene, tmp_path):
    """A base colour factor other than white with a texture: Blender's glTF
    importer multiplies them in a Mix node before Base Color.  From
    Principled BSDF gives the factor as the material's colours (GL's
    glMaterial with the texture modulating it) and links the Image Texture
    itself, which the render engine and the oracle sample (through the Mix
    the engine drew it untextured): Cycles against the oracle's composite."""
    from bl_ext.user_default.fixed_function.addon.engine import textures
    material = _converted_gltf_blend_leaf(scene, tmp_path, factor=(1.0, 0.4, 0.2, 0.8))
    assert any(n.bl_idname == "ShaderNodeMix" for n in material.node_tree.nodes)  # the importer's factor
    with bpy.context.temp_override(material=material, scene=scene):
        assert bpy.ops.fixed_function.apply_preset(preset="CONVERT_PRINCIPLED") == {"FINISHED"}
    ff = material.fixed_function
    assert (ff.blend, ff.texture_mode, round(ff.alpha, 6)) == ("ALPHA", "MODULATE", 0.8)
    assert np.allclose(ff.diffuse, (1.0, 0.4, 0.2)) and np.allclose(ff.ambient, (0.25, 0.1, 0.05))
    bpy.ops.fixed_function.sync()
    source, why = textures.texture_source(material)
    assert why is None and source is not None and source.image.name.startswith("ramp")
    worst, interior = _cycles_against_the_composite(scene, tmp_path)
    assert worst <= BOUNDS["CYCLES"] and interior > 1000, worst

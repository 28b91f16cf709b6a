"""glColor and textures: GL_COLOR_MATERIAL from a colour attribute or the
object's colour, the texture environment, and the separate specular colour,
rendered by Cycles and compared per pixel with the oracle (the colour and
texture each pixel read come through AOVs; the ray-cast measure reads the
colour attribute from the mesh itself), and the colour-material equations
against Mesa's own."""

import json
import math

import bpy
import numpy as np
import pytest

from devtools import mesa_gl
from devtools import harness, scenes
from devtools.compare import BOUNDS
from bl_ext.user_default.fixed_function.nodes import vertex_lighting

MODES = ("AMBIENT_AND_DIFFUSE", "AMBIENT", "DIFFUSE", "SPECULAR", "EMISSION")
TEXTURE_MODES = ("MODULATE", "REPLACE", "DECAL", "ADD")


def _modules():
    from bl_ext.user_default.fixed_function.addon import material_setup, sync
    from bl_ext.user_default.fixed_function.nodes import material as material_tree
    return material_setup, sync, material_tree


def colour_attribute(obj, name="Col", domain="POINT", kind="FLOAT_COLOR", seed=0, low=0.0, high=1.0):
    """A random colour attribute (linear values as the API reads them)."""
    attribute = obj.data.color_attributes.new(name, kind, domain)
    values = np.random.default_rng(seed).uniform(low, high, (len(attribute.data), 4))
    values[:, 3] = 1.0
    attribute.data.foreach_set("color", values.ravel())
    return attribute


def lit_scene(scene, size=40, **material):
    scenes.add_camera(scene, location=(0.5, -6.0, 1.0), lens=45)
    settings = dict(model="BLINN_PHONG", ambient=(0.2, 0.15, 0.1), diffuse=(0.8, 0.5, 0.3),
                    specular=(0.9, 0.9, 0.9), shininess=24.0, emission=(0.02, 0.0, 0.03))
    settings.update(material)
    mat = scenes.ff_material("Surface", **settings)
    sphere = scenes.add_sphere(scene, mat, segments=24, rings=12)
    scenes.add_light(scene, "POINT", location=(2.0, -2.5, 1.5), name="Point", ambient=(0.1, 0.1, 0.1),
                     quadratic_attenuation=0.05)
    scenes.add_light(scene, "SPOT", location=(-1.5, -3.0, 2.0), name="Spot", spot_size=math.radians(50),
                     spot_exponent=4.0, color=(0.6, 0.8, 1.0))
    scenes.add_light(scene, "SUN", location=(0.0, -3.0, 3.0), name="Sun", color=(0.4, 0.4, 0.3))
    harness.configure_exact_render(scene, size, size)
    return mat, sphere


def texture_node(material):
    from bl_ext.user_default.fixed_function.nodes import texture
    return texture.texture_node(material.node_tree)


def image_texture(material, alpha=True, seed=1, low=0.0, high=1.0):
    """An 8 x 8 image texture with random colours and alpha, linked into the
    generated Texture node."""
    image = bpy.data.images.new("Tex", 8, 8, alpha=alpha, float_buffer=True)
    pixels = np.random.default_rng(seed).uniform(low, high, (64, 4))
    if not alpha:
        pixels[:, 3] = 1.0
    image.pixels.foreach_set(pixels.ravel().astype(np.float32))
    tree = material.node_tree
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image, node.interpolation = image, "Closest"
    target = texture_node(material)
    tree.links.new(node.outputs["Color"], target.inputs["Texture Color"])
    tree.links.new(node.outputs["Alpha"], target.inputs["Texture Alpha"])
    return node


def procedural_texture(material):
    tree = material.node_tree
    noise = tree.nodes.new("ShaderNodeTexNoise")
    noise.inputs["Scale"].default_value = 3.0
    wave = tree.nodes.new("ShaderNodeTexWave")
    target = texture_node(material)
    tree.links.new(noise.outputs["Color"], target.inputs["Texture Color"])
    tree.links.new(wave.outputs["Fac"], target.inputs["Texture Alpha"])
    return noise


def check(result, raycast=True, min_covered=150):
    assert result["covered"] > min_covered
    assert result["ambiguous"] < 0.05 * result["covered"]
    assert result["aov_max"] <= BOUNDS["CYCLES"], result["aov_max"]
    if raycast:
        assert result["ray_interior_max"] <= BOUNDS["RAY_INTERIOR"], result["ray_interior_max"]


@pytest.mark.parametrize("mode", MODES)
def test_colour_material_from_a_colour_attribute(scene, compare, mode):
    """Each glColorMaterial mode, from a per-vertex colour attribute; the
    ray-cast measure interpolates the attribute from the mesh, so a wrong
    attribute (or none) read by the tree fails there."""
    mat, sphere = lit_scene(scene)
    colour_attribute(sphere, seed=3)
    mat.fixed_function.color_material = mode
    result = compare(scene)
    print(f"{mode}: aov {result['aov_max']:.2e}, ray interior {result['ray_interior_max']:.2e}")
    check(result)
    plain = mat.fixed_function.color_material
    assert plain == mode


@pytest.mark.parametrize("domain, kind, name", [("CORNER", "BYTE_COLOR", ""), ("POINT", "FLOAT_COLOR", "Paint"),
                                               ("CORNER", "BYTE_COLOR", "Paint")])
def test_colour_attribute_by_name_or_default(scene, compare, domain, kind, name):
    """A named attribute is read by name (not the default one); an empty
    name reads the mesh's default colour attribute; byte colours are read
    as linear values."""
    mat, sphere = lit_scene(scene)
    colour_attribute(sphere, "Other", seed=11)  # the default unless a name says otherwise
    colour_attribute(sphere, "Paint" if name else "Col", domain, kind, seed=5)
    if not name:
        sphere.data.color_attributes.render_color_index = 1
        sphere.data.color_attributes.active_color_index = 1
    mat.fixed_function.color_material = "AMBIENT_AND_DIFFUSE"
    mat.fixed_function.color_attribute = name
    result = compare(scene)
    check(result, raycast=False)
    # The ray-cast measure reads 8-bit colours as the Python API decodes them
    # to linear; with those it measured 1.006e-3 on Blender 5.2.3 (within 1e-3
    # on 5.0.1), so it gets twice the bound there.  The AOV measure above, at
    # the render's own points and colours, holds 1e-4 on both.
    assert result["ray_interior_max"] <= BOUNDS["RAY_INTERIOR"] * (2 if kind == "BYTE_COLOR" else 1)


def test_object_colour_one_material_for_many_objects(scene, compare):
    """OBJECT colour: three spheres in three colours share one material and
    one tree; recolouring an object rebuilds nothing."""
    _setup, sync, material_tree = _modules()
    mat, sphere = lit_scene(scene, size=48, color_material="AMBIENT_AND_DIFFUSE", color_source="OBJECT")
    sphere.scale = (0.6, 0.6, 0.6)
    sphere.location.x = -1.5
    sphere.color = (1.0, 0.1, 0.1, 1.0)
    for x, colour in ((0.0, (0.1, 1.0, 0.2, 1.0)), (1.5, (0.2, 0.3, 1.0, 1.0))):
        other = scenes.add_sphere(scene, mat, location=(x, 0.0, 0.0), radius=0.6, segments=24, rings=12,
                                  name="Other")
        other.color = colour
    result = compare(scene)
    check(result)
    image = result["image"]
    left, right = image[:, :16][image[:, :16, 3] > 0.5], image[:, 32:][image[:, 32:, 3] > 0.5]
    assert left[:, 0].mean() > 2 * left[:, 2].mean()  # the red one is red, on the left
    assert right[:, 2].mean() > 2 * right[:, 0].mean()  # the blue one on the right
    sphere.color = (0.0, 0.0, 0.0, 1.0)
    report = sync.sync_scene(scene)
    assert report.rebuilt == 0 and report.values_written == 0
    assert len([m for m in bpy.data.materials if m.fixed_function.enabled]) == 1


@pytest.mark.parametrize("mode", TEXTURE_MODES)
@pytest.mark.parametrize("texture", ["image", "procedural"])
def test_texture_environment(scene, compare, mode, texture):
    mat, _sphere = lit_scene(scene, texture_mode=mode)
    bpy.ops.fixed_function.sync()
    (image_texture if texture == "image" else procedural_texture)(mat)
    result = compare(scene, raycast=False)
    print(f"{mode} {texture}: aov {result['aov_max']:.2e}")
    check(result, raycast=False)


@pytest.mark.parametrize("separate", [False, True])
def test_separate_specular_keeps_highlights_white_on_dark_textures(scene, compare, separate):
    """A dark texture, modulated: the highlight is darkened with it unless
    the specular colour is separate (added after texturing)."""
    scene.fixed_function.separate_specular = separate
    mat, _sphere = lit_scene(scene, texture_mode="MODULATE", specular=(1.0, 1.0, 1.0), shininess=16.0)
    bpy.ops.fixed_function.sync()
    image_texture(mat, alpha=False, low=0.05, high=0.15)
    result = compare(scene, raycast=False)
    check(result, raycast=False)
    brightest = result["image"][..., :3].max()
    print(f"separate {separate}: brightest {brightest:.3f}")
    assert (brightest > 0.9) if separate else (brightest < 0.2)


def test_colour_texture_and_separate_specular_together(scene, compare):
    scene.fixed_function.separate_specular = True
    scene.fixed_function.local_viewer = True
    mat, sphere = lit_scene(scene, texture_mode="DECAL", color_material="SPECULAR")
    colour_attribute(sphere, seed=8)
    bpy.ops.fixed_function.sync()
    image_texture(mat)
    check(compare(scene, raycast=False), raycast=False)


def test_texture_link_survives_rebuilds_and_turning_off_and_on(scene, compare):
    mat, _sphere = lit_scene(scene, texture_mode="MODULATE")
    bpy.ops.fixed_function.sync()
    node = image_texture(mat)

    def source():
        socket = texture_node(mat).inputs["Texture Color"]
        return socket.links[0].from_node if socket.is_linked else None

    mat.fixed_function.model = "PHONG"  # a rebuild
    assert source() == node
    mat.fixed_function.enabled = False
    assert node.name in mat.node_tree.nodes  # the artist's texture node stays
    mat.fixed_function.enabled = True
    assert source() == node
    check(compare(scene, raycast=False), raycast=False)
    mat.node_tree.links.remove(texture_node(mat).inputs["Texture Color"].links[0])
    mat.fixed_function.model = "BLINN_PHONG"  # unlinked by the artist: stays unlinked
    assert source() is None


def test_convert_principled_keeps_the_base_color_texture(scene, compare):
    """From Principled BSDF: the Image Texture on Base Color becomes the
    texture (MODULATE over a white diffuse), not the socket's grey, and
    what could not be converted is said."""
    mat, _sphere = lit_scene(scene)
    mat.fixed_function.enabled = False
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    image = bpy.data.images.new("Wood", 8, 8, float_buffer=True)
    image.pixels.foreach_set(np.random.default_rng(4).uniform(0.2, 1.0, 256).astype(np.float32))
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    tree.links.new(tree.nodes.new("ShaderNodeTexNoise").outputs["Fac"], bsdf.inputs["Roughness"])
    with bpy.context.temp_override(material=mat, scene=scene):
        assert bpy.ops.fixed_function.apply_preset(preset="CONVERT_PRINCIPLED") == {"FINISHED"}
    material_setup, _sync, _tree = _modules()
    notes = material_setup.principled_conversion(mat).notes
    assert any(note.startswith("Roughness is linked") for note in notes)
    ff = mat.fixed_function
    assert ff.enabled and ff.texture_mode == "MODULATE" and tuple(ff.diffuse) == (1.0, 1.0, 1.0)
    assert texture_node(mat).inputs["Texture Color"].links[0].from_node == tex
    check(compare(scene, raycast=False), raycast=False)


def _grouped_principled(material, depth=2):
    """The material's Principled BSDF moved inside a node group nested
    ``depth`` times (as the glTF importer of Blender 2.8x grouped it, and
    artists group theirs): its Base Color comes from a "Colour" input of
    each group, out to the outermost group node in the material's tree, and
    its shader out through each group's output."""
    tree = material.node_tree
    output = tree.nodes["Material Output"]
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    inner = None
    for level in range(depth):
        group = bpy.data.node_groups.new(f"Level {level}", "ShaderNodeTree")
        group.interface.new_socket("Colour", in_out="INPUT", socket_type="NodeSocketColor")
        group.interface.new_socket("Shader", in_out="OUTPUT", socket_type="NodeSocketShader")
        group_in, group_out = group.nodes.new("NodeGroupInput"), group.nodes.new("NodeGroupOutput")
        if inner is None:
            bsdf = group.nodes.new("ShaderNodeBsdfPrincipled")
            bsdf.inputs["Roughness"].default_value = 0.4
            group.links.new(group_in.outputs["Colour"], bsdf.inputs["Base Color"])
            group.links.new(bsdf.outputs[0], group_out.inputs["Shader"])
        else:
            node = group.nodes.new("ShaderNodeGroup")
            node.node_tree = inner
            group.links.new(group_in.outputs["Colour"], node.inputs["Colour"])
            group.links.new(node.outputs["Shader"], group_out.inputs["Shader"])
        inner = group
    outer = tree.nodes.new("ShaderNodeGroup")
    outer.node_tree = inner
    outer.inputs["Colour"].default_value = (0.2, 0.5, 0.9, 1.0)
    tree.links.new(outer.outputs["Shader"], output.inputs["Surface"])
    return outer


def test_a_principled_bsdf_inside_groups_nested_twice_is_converted(scene, compare):
    """From Principled BSDF finds it inside groups at any depth, with the
    colour the outermost group node gives it, then the texture linked into
    that group input in the material's tree ("no Principled BSDF" before)."""
    mat, _sphere = lit_scene(scene)
    mat.fixed_function.enabled = False
    outer = _grouped_principled(mat)
    material_setup, _sync, _tree = _modules()
    conversion = material_setup.principled_conversion(mat)
    assert conversion is not None and conversion.params.diffuse == pytest.approx((0.2, 0.5, 0.9))
    assert conversion.params.shininess == pytest.approx(2 / 0.4 ** 4 - 2) and not conversion.texture
    assert "its Principled BSDF is inside node group 'Level 1' > 'Level 0'" in conversion.notes
    image = bpy.data.images.new("Wood", 8, 8, float_buffer=True)
    image.pixels.foreach_set(np.random.default_rng(5).uniform(0.2, 1.0, 256).astype(np.float32))
    tex = mat.node_tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, "Closest"
    mat.node_tree.links.new(tex.outputs["Color"], outer.inputs["Colour"])
    with bpy.context.temp_override(material=mat, scene=scene):
        assert bpy.ops.fixed_function.apply_preset(preset="CONVERT_PRINCIPLED") == {"FINISHED"}
    ff = mat.fixed_function
    assert ff.enabled and ff.texture_mode == "MODULATE" and tuple(ff.diffuse) == (1.0, 1.0, 1.0)
    assert texture_node(mat).inputs["Texture Color"].links[0].from_node == tex
    check(compare(scene, raycast=False), raycast=False)


def test_startup_cube_with_vertex_colours_and_bad_values(compare):
    """Blender's startup Cube: a colour attribute painted with NaN, Inf and
    out-of-range values, and a material asking for a missing attribute
    name: no NaN, the colours clamped to [0, 1] as GL's range."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    harness.configure_exact_render(scene, 32, 32)
    cube = bpy.data.objects["Cube"]
    attribute = colour_attribute(cube, seed=2, low=-0.5, high=1.8)
    values = np.empty(len(attribute.data) * 4)
    attribute.data.foreach_get("color", values)
    values[0::12], values[1::12], values[6::12] = np.nan, np.inf, -np.inf  # on every corner of the cube
    attribute.data.foreach_set("color", values)
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.color_material = "DIFFUSE"
    result = compare(scene, raycast=False)
    assert result["finite"]
    mat.fixed_function.color_attribute = "No Such Attribute"
    result = compare(scene, raycast=False)
    assert result["finite"] and result["aov_max"] <= BOUNDS["CYCLES"]


def test_culling_allows_for_the_tracked_colour(scene):
    """A material whose own diffuse is black but follows glColor still
    needs every light: the colour it gets can be white."""
    _setup, _sync, material_tree = _modules()
    mat, _sphere = lit_scene(scene, diffuse=(0.0, 0.0, 0.0), ambient=(0.0, 0.0, 0.0), specular=(0.0, 0.0, 0.0))
    bpy.ops.fixed_function.sync()
    assert material_tree.light_node_count(mat) == 0
    mat.fixed_function.color_material = "DIFFUSE"
    assert material_tree.light_node_count(mat) == 3


@pytest.mark.skipif(mesa_gl.available() is not None, reason=mesa_gl.available() or "")
@pytest.mark.parametrize("mode", MODES)
def test_colour_material_matches_mesa(ff, mode):
    """Mesa's GL_COLOR_MATERIAL, one glColor per point, against the oracle."""
    import dataclasses
    import oracle
    from devtools.mesa_gl import TOLERANCE, random_case
    for seed in range(4):
        material, gl_scene, lights, points, normals = random_case(seed)
        material = dataclasses.replace(material, color_material=mode)
        colours = np.random.default_rng(seed + 100).uniform(0.0, 1.0, (len(points), 3))
        mesa = mesa_gl.lit_colours(points, normals, material, lights, gl_scene, colours=colours)
        ours = oracle.shade(points, normals, np.zeros(len(points), bool), material, lights, gl_scene, np.eye(4),
                            colour=colours)
        plain = oracle.shade(points, normals, np.zeros(len(points), bool), material, lights, gl_scene, np.eye(4))
        use = ~ours.ambiguous
        err = np.abs(mesa - ours.colour).max(axis=1)[use].max()
        print(f"{mode} seed {seed}: max |Mesa - oracle| {err:.2e}")
        assert err <= TOLERANCE
        assert np.abs(ours.colour - plain.colour).max() > 10 * TOLERANCE  # the colour did matter


@pytest.mark.slow
@pytest.mark.parametrize("source", ["ATTRIBUTE", "OBJECT"])
def test_eevee_colour_and_texture(scene, compare, source):
    """EEVEE reads the same colour and texture (its half-float film stores
    the colour and texture AOVs to 11 bits: EEVEE's 2e-3 bound holds)."""
    scene.fixed_function.separate_specular = True
    mat, sphere = lit_scene(scene, texture_mode="MODULATE", color_material="AMBIENT_AND_DIFFUSE",
                            color_source=source)
    colour_attribute(sphere, seed=6)
    sphere.color = (0.9, 0.5, 0.2, 1.0)
    bpy.ops.fixed_function.sync()
    image_texture(mat, low=0.3)
    harness.configure_exact_render(scene, 40, 40, engine="EEVEE")
    result = compare(scene, raycast=False)
    print(f"EEVEE {source}: interior {result['aov_interior_max']:.2e}, band {result['aov_band_pixels']} px")
    assert result["covered"] > 150
    assert result["aov_interior_max"] <= BOUNDS["EEVEE"]


def test_batch_convert_principled_keeps_the_texture_and_says_what_it_could_not(tmp_path, scene):
    """``render.py --convert-principled --check`` on a saved file whose
    Principled BSDF has an image on Base Color and a texture on Roughness."""
    from devtools.runs import own_lines, run
    mat, _sphere = lit_scene(scene)
    mat.fixed_function.enabled = False
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    image = bpy.data.images.new("Red", 8, 8, float_buffer=True)
    image.pixels.foreach_set(np.tile(np.float32([1.0, 0.05, 0.05, 1.0]), 64))  # the socket itself stays grey
    image.pack()
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image = image
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    tree.links.new(tree.nodes.new("ShaderNodeTexNoise").outputs["Fac"], bsdf.inputs["Roughness"])
    scene.render.engine = "CYCLES"
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "painted.blend"))
    result = run(tmp_path / "painted.blend", "--convert-principled", "--check", "-o", "out.png", "--json", "-",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert own_lines(result.stderr) == ["render.py: note: 'Surface': Roughness is linked: its unlinked value "
                                        "0.5 is used"]
    (frame,) = json.loads(result.stdout)["frames"]
    assert frame["max_error"] <= 1e-4 and frame["finite"]
    # The red image, not the socket's grey, colours the sphere.
    import OpenImageIO as oiio
    pixels = np.asarray(oiio.ImageBuf(str(tmp_path / "out.png")).get_pixels(oiio.FLOAT))
    lit = pixels[pixels[..., 3] > 0.5][:, :3]
    assert np.median(lit[:, 2]) < 0.5 * np.median(lit[:, 0])


def test_material_panel_shows_the_colour_and_texture_settings(scene):
    """The material panel draws the new settings, each a real property, and
    offers the active mesh's colour attributes by name."""
    from types import SimpleNamespace
    from bl_ext.user_default.fixed_function.addon import panels

    class Layout:
        def __init__(self):
            self.drawn = []

        def column(self, **_kw):
            return self

        def prop(self, owner, name, **_kw):
            assert hasattr(owner, name), name
            self.drawn.append(name)

        def prop_search(self, owner, name, search_owner, search_name, **_kw):
            assert hasattr(owner, name) and hasattr(search_owner, search_name)
            self.drawn.append(f"{name} in {search_name}")

        def operator(self, *_args, **_kw):
            pass

        operator_menu_enum = label = operator

    mat, sphere = lit_scene(scene, color_material="DIFFUSE", texture_mode="DECAL")
    layout = Layout()
    context = SimpleNamespace(material=mat, object=sphere, scene=scene)
    panels.MATERIAL_PT_fixed_function.draw(SimpleNamespace(layout=layout), context)
    assert {"color_material", "color_source", "color_attribute in color_attributes",
            "texture_mode"} <= set(layout.drawn)
    layout = Layout()
    panels.SCENE_PT_fixed_function.draw(SimpleNamespace(layout=layout), SimpleNamespace(scene=scene))
    assert "separate_specular" in layout.drawn


def test_animated_light_and_object_colours_render_with_no_sync(assert_frames_exact):
    """Blender's startup scene: the Cube's "Material" follows a colour
    attribute, a second cube's material its keyframed object colour, under
    the keyframed "Light": every frame exact with no sync."""
    from devtools.scenes import startup
    scene = startup()
    cube = bpy.data.objects["Cube"]
    colour_attribute(cube, seed=9)
    mat = bpy.data.materials["Material"]
    mat.fixed_function.enabled = True
    mat.fixed_function.color_material = "AMBIENT_AND_DIFFUSE"
    other = cube.copy()
    other.data = cube.data.copy()
    other.location = (2.5, 0.0, 0.0)
    scene.collection.objects.link(other)
    by_object = scenes.ff_material("By Object", color_material="DIFFUSE", color_source="OBJECT")
    other.data.materials[0] = by_object
    light = bpy.data.objects["Light"]
    for frame, colour, tint in ((1, (1.0, 1.0, 1.0), (1.0, 0.2, 0.2, 1.0)), (3, (0.2, 0.4, 1.0), (0.2, 1.0, 0.2, 1.0))):
        light.data.color = colour
        light.data.keyframe_insert("color", frame=frame)
        other.color = tint
        other.keyframe_insert("color", frame=frame)
    assert_frames_exact(scene)


# --------------------------------------------------------------------------
# Per vertex: glColor read at the corners, the texture per pixel


def _vertex_check(result, pixels=150):
    from devtools.vertex_adapter import CORNER_TOLERANCE, RENDER_TOLERANCE
    assert result["finite"] and not result["missing"], result["missing"]
    assert result["corner_max"] <= CORNER_TOLERANCE, result["corner_max"]
    assert result["pixels"] > pixels
    assert result["render_max"] <= RENDER_TOLERANCE, result["render_max"]


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
@pytest.mark.parametrize("mode, source", [("AMBIENT_AND_DIFFUSE", "ATTRIBUTE"), ("SPECULAR", "ATTRIBUTE"),
                                          ("EMISSION", "ATTRIBUTE"), ("DIFFUSE", "OBJECT")])
def test_per_vertex_colour_material(scene, tmp_path, shade_model, mode, source):
    """GL lights each vertex with its own glColor: the stored corner colours
    and the render against the per-vertex oracle fed the mesh's colours."""
    from devtools import vertex_adapter
    mat, sphere = lit_scene(scene, size=48, shade_model=shade_model, color_material=mode, color_source=source)
    colour_attribute(sphere, "Paint", seed=12)
    colour_attribute(sphere, "Other", "CORNER", "BYTE_COLOR", seed=13)
    mat.fixed_function.color_attribute = "Paint"
    sphere.color = (0.2, 0.9, 0.4, 1.0)
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    print(f"{shade_model} {mode} {source}: corners {result['corner_max']:.1e}, render {result['render_max']:.1e}")
    _vertex_check(result)
    colours = result["reference"].corners[0].colour  # what the oracle fed the corners: the named attribute
    if source == "OBJECT":
        assert np.abs(colours - (0.2, 0.9, 0.4)).max() < 1e-6
    else:
        assert np.ptp(colours, axis=0).min() > 0.5


@pytest.mark.parametrize("separate", [False, True])
@pytest.mark.parametrize("texture_mode", ["NONE", "MODULATE", "DECAL"])
def test_per_vertex_texture_and_separate_specular(scene, tmp_path, separate, texture_mode):
    """The texture applies per pixel to the interpolated colour; with
    separate specular the corners carry their specular sums apart, which
    changes the image even without a texture where a corner's colour clips."""
    from devtools import vertex_adapter
    scene.fixed_function.separate_specular = separate
    mat, _sphere = lit_scene(scene, size=48, shade_model="SMOOTH", texture_mode=texture_mode,
                             diffuse=(1.0, 0.9, 0.8), specular=(1.0, 1.0, 1.0), shininess=6.0)
    if texture_mode != "NONE":
        bpy.ops.fixed_function.sync()
        image_texture(mat, low=0.2)
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    _vertex_check(result)
    corners = result["reference"].corners[0]
    if separate:
        assert corners.front_specular is not None and corners.front_specular.max() > 0.5
        clipped = (corners.front + corners.front_specular).max(axis=-1) > 1.0
        assert clipped.any()  # where GL's two sums differ from one clamped sum


@pytest.mark.skipif(mesa_gl.available() is not None, reason=mesa_gl.available() or "")
def test_per_vertex_colour_material_matches_mesa(scene):
    """Mesa's per-vertex lighting with GL_COLOR_MATERIAL and one glColor per
    vertex (feedback mode) against the corner colours the modifier stored."""
    import dataclasses
    from devtools import vertex_adapter
    mat, sphere = lit_scene(scene, shade_model="SMOOTH", color_material="AMBIENT_AND_DIFFUSE")
    colour_attribute(sphere, seed=21)
    result = vertex_adapter.measure(scene, None, render=False)
    reference = result["reference"]
    camera = np.asarray(reference.camera.matrix, float)
    corners = reference.corners[0]
    material, lights = reference.materials[0], reference.lights_per_material[0]
    eye_lights = [dataclasses.replace(light, matrix=mesa_gl.eye_matrix(light.matrix, camera)) for light in lights]
    p = np.c_[corners.position, np.ones(len(corners.position))] @ np.linalg.inv(camera).T
    n = corners.normal @ camera[:3, :3]
    mesa = mesa_gl.lit_colours(p[:, :3], n, material, eye_lights, reference.scene, extent=100.0,
                               colours=corners.colour)
    ambiguous = reference.corner_reference(corners).ambiguous
    err = np.abs(mesa - corners.front).max(axis=-1)[~ambiguous]
    print(f"max |Mesa - stored corner colour| {err.max():.2e} over {len(err)} corners")
    assert len(err) > 100 and err.max() <= mesa_gl.TOLERANCE


# Found by a new user's tries (each failed before its fix)


def test_a_damaged_texture_node_is_repaired_and_turning_off_still_restores(scene, compare):
    _setup, sync, material_tree = _modules()
    mat, _sphere = lit_scene(scene, texture_mode="MODULATE")
    bpy.ops.fixed_function.sync()
    image = image_texture(mat)
    scene.fixed_function.two_sided = True  # a sync: the link is remembered
    texture_node(mat).node_tree = None  # the artist clears the generated node's group
    report = sync.sync_scene(scene, verify=True)
    assert report.error is None and report.rebuilt == 1
    assert texture_node(mat).inputs["Texture Color"].links[0].from_node == image  # linked again
    check(compare(scene, raycast=False), raycast=False)
    group = texture_node(mat).node_tree
    group.interface.items_tree["Texture Color"].name = "Renamed"  # the shared group's input renamed
    assert sync.sync_scene(scene, verify=True).error is None
    mat.fixed_function.enabled = False
    assert sync.last_report.error is None
    assert not material_tree.generated_nodes(mat.node_tree)
    assert mat.node_tree.get_output_node("ALL").name == "Material Output"


def test_lambert_has_no_highlight_whatever_the_colour_and_specialization(scene, compare):
    images = []
    for specialize in (True, False):
        scene = harness.new_scene()
        scene.fixed_function.specialize = specialize
        mat, sphere = lit_scene(scene, model="LAMBERT", color_material="SPECULAR")
        colour_attribute(sphere, seed=1)
        result = compare(scene)
        check(result)
        images.append(result["image"])
    assert np.abs(images[0] - images[1]).max() < 1e-5


def test_converting_again_follows_the_new_base_color(scene):
    material_setup, _sync, _tree = _modules()
    mat, _sphere = lit_scene(scene)
    mat.fixed_function.enabled = False
    tree = mat.node_tree
    bsdf = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    first, second = tree.nodes.new("ShaderNodeTexImage"), tree.nodes.new("ShaderNodeTexChecker")
    tree.links.new(first.outputs["Color"], bsdf.inputs["Base Color"])
    tree.links.new(first.outputs["Alpha"], bsdf.inputs["Alpha"])
    material_setup.apply_conversion(mat, material_setup.principled_conversion(mat), scene)
    mat.fixed_function.enabled = True
    target = texture_node(mat)
    assert target.inputs["Texture Alpha"].links[0].from_node == first
    tree.links.new(second.outputs["Color"], bsdf.inputs["Base Color"])
    tree.links.remove(bsdf.inputs["Alpha"].links[0])
    material_setup.apply_conversion(mat, material_setup.principled_conversion(mat), scene)
    target = texture_node(mat)
    assert target.inputs["Texture Color"].links[0].from_node == second
    assert not target.inputs["Texture Alpha"].is_linked
    mat.fixed_function.model = "PHONG"  # a rebuild keeps it so
    assert texture_node(mat).inputs["Texture Color"].links[0].from_node == second


def test_a_muted_texture_link_stays_muted(scene, compare):
    mat, _sphere = lit_scene(scene, texture_mode="MODULATE")
    bpy.ops.fixed_function.sync()
    image_texture(mat)
    for link in texture_node(mat).inputs["Texture Color"].links:
        link.is_muted = True
    check(compare(scene, raycast=False), raycast=False)  # the oracle reads no texture colour either
    mat.fixed_function.model = "PHONG"  # a rebuild
    mat.fixed_function.enabled = False
    mat.fixed_function.enabled = True
    (link,) = texture_node(mat).inputs["Texture Color"].links
    assert link.is_muted
    check(compare(scene, raycast=False), raycast=False)


def test_keyframed_tree_shaping_settings_are_reported(scene):
    _setup, sync, _tree = _modules()
    mat, _sphere = lit_scene(scene, texture_mode="MODULATE")
    mat.fixed_function.keyframe_insert("texture_mode", frame=1)
    mat.fixed_function.keyframe_insert("color_material", frame=1)
    scene.fixed_function.keyframe_insert("separate_specular", frame=1)
    report = sync.sync_scene(scene)
    assert ("Material 'Surface' has color_material, texture_mode keyframed: the tree follows them at sync "
            "(sync each frame, as render.py does)") in report.messages
    assert any(m.startswith("Scene 'Scene' has separate_specular keyframed") for m in report.messages)


def test_a_nan_texture_alpha_renders_the_texture_in_decal_never_nan(scene, render):
    """DECAL with a NaN alpha (set through Python): the alpha is 1, as the
    texture clamp takes any NaN, so the render is the texture's colour, the
    same on every Blender (5.0 rendered white: its NaN went through the
    alpha's clamp and the lit colour's final clamp took it to 1; 4.5 the
    texture colour)."""
    mat, _sphere = lit_scene(scene, texture_mode="DECAL", ambient=(0.0, 0.0, 0.0), diffuse=(0.0, 0.0, 0.0),
                             specular=(0.0, 0.0, 0.0), emission=(0.1, 0.1, 0.1))
    bpy.ops.fixed_function.sync()
    rgb = mat.node_tree.nodes.new("ShaderNodeRGB")
    rgb.outputs[0].default_value = (0.9, 0.5, 0.2, 1.0)
    mat.node_tree.links.new(rgb.outputs[0], texture_node(mat).inputs["Texture Color"])
    texture_node(mat).inputs["Texture Alpha"].default_value = float("nan")
    image = harness.combined(render(scene)[0])
    assert np.isfinite(image).all()
    lit = image[image[..., 3] > 0.5][:, :3]
    assert len(lit) > 100 and np.abs(lit - (0.9, 0.5, 0.2)).max() < 1e-6


def test_nan_colours_compare_exactly_and_nan_textures_finite(scene, compare, backend):
    """A NaN in a colour attribute spreads over the triangles touching it
    and is clamped to 1, in Cycles and in the oracle (both measures exact);
    a NaN texture value (a socket set through Python) renders finite, and
    the oracle gives a number for it too (Cycles takes such a constant to 0
    in one place and 1 in another, so no bound is claimed there, nor for
    any NaN with OSL)."""
    mat, sphere = lit_scene(scene, texture_mode="MODULATE", color_material="DIFFUSE")
    attribute = colour_attribute(sphere, seed=4)
    values = np.empty(len(attribute.data) * 4)
    attribute.data.foreach_get("color", values)
    values[0::8] = np.nan
    attribute.data.foreach_set("color", values)
    result = compare(scene)
    if backend == "osl":  # OSL's clamp takes a NaN elsewhere than SVM's: finite, no bound claimed
        assert result["finite"]
        return
    check(result)
    bpy.ops.fixed_function.sync()
    nan = mat.node_tree.nodes.new("ShaderNodeValue")
    nan.outputs[0].default_value = float("nan")
    mat.node_tree.links.new(nan.outputs[0], texture_node(mat).inputs["Texture Color"])
    result = compare(scene)
    assert result["finite"] and np.isfinite(result["aov_max"]) and np.isfinite(result["ray_interior_max"])


def test_an_alpha_from_a_colour_output_is_compared_as_blender_converts_it(scene, compare):
    mat, _sphere = lit_scene(scene, texture_mode="DECAL")
    bpy.ops.fixed_function.sync()
    noise = mat.node_tree.nodes.new("ShaderNodeTexNoise")
    mat.node_tree.links.new(noise.outputs["Color"], texture_node(mat).inputs["Texture Alpha"])
    check(compare(scene, raycast=False), raycast=False)


def test_convert_principled_says_what_it_drops(scene):
    material_setup, _sync, _tree = _modules()
    mat = scenes.new_material("Glass")
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Alpha"].default_value = 0.4
    bsdf.inputs["Transmission Weight"].default_value = 1.0
    bsdf.inputs["Coat Weight"].default_value = 0.5
    notes = material_setup.principled_conversion(mat).notes
    assert "Alpha is brought over as the material's alpha: without an Alpha Test the surface stays opaque " \
        "(GL's blending is off)" in notes
    assert {"Transmission is not converted", "Coat is not converted"} <= set(notes)
    mat.node_tree.links.new(mat.node_tree.nodes.new("ShaderNodeTexNoise").outputs["Fac"], bsdf.inputs["Alpha"])
    from core.sockets import S
    conversion = material_setup.principled_conversion(mat)
    assert conversion.texture[S.TEXTURE_ALPHA][0].bl_idname == "ShaderNodeTexNoise"  # white colour, its alpha
    assert conversion.params.texture_mode == "MODULATE" and S.TEXTURE_COLOR not in conversion.texture


def test_a_texture_record_copied_into_another_material_links_nothing(scene):
    mat, sphere = lit_scene(scene, texture_mode="MODULATE")
    bpy.ops.fixed_function.sync()
    checker = mat.node_tree.nodes.new("ShaderNodeTexChecker")
    mat.node_tree.links.new(checker.outputs["Color"], texture_node(mat).inputs["Texture Color"])
    mat.fixed_function.model = "PHONG"  # a rebuild records the feed on the checker
    other = scenes.new_material("Other")
    pasted = other.node_tree.nodes.new("ShaderNodeTexChecker")
    pasted["_ff_texture_feeds"] = checker["_ff_texture_feeds"].to_dict()  # what copy and paste carries
    sphere.data.materials.append(other)
    other.fixed_function.enabled = True
    other.fixed_function.texture_mode = "MODULATE"
    assert not texture_node(other).inputs["Texture Color"].is_linked


def test_per_vertex_corner_colours_split_smooth_vertices(scene, tmp_path):
    """A corner colour attribute gives one smooth vertex several glColors:
    GL's split vertices, each lit with its own colour."""
    from devtools import vertex_adapter
    mat, sphere = lit_scene(scene, size=48, shade_model="SMOOTH", color_material="AMBIENT_AND_DIFFUSE")
    colour_attribute(sphere, "Col", "CORNER", seed=31)
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    _vertex_check(result)


# --------------------------------------------------------------------------
# Found by a new user's tries of the three features together (each failed
# before its fix)


def _startup_cube(size=32):
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    harness.configure_exact_render(scene, size, size)
    return scene, bpy.data.objects["Cube"], bpy.data.materials["Material"]


def test_per_vertex_material_in_a_slot_linked_to_the_object(tmp_path):
    from devtools import vertex_adapter
    scene, cube, _material = _startup_cube()
    smooth = scenes.ff_material("Smooth", shade_model="SMOOTH")
    cube.material_slots[0].link = "OBJECT"
    cube.material_slots[0].material = smooth
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    _vertex_check(result, pixels=40)
    assert result["image"][..., :3].max() > 0.3  # lit, not black


def test_per_vertex_lighting_after_a_modifier_pinned_last(tmp_path):
    """Shade Auto Smooth adds Smooth by Angle pinned last: the generated
    modifier is pinned too and goes after it, after every artist modifier."""
    from devtools import vertex_adapter
    scene, cube, material = _startup_cube()
    bpy.context.view_layer.objects.active = cube
    cube.select_set(True)
    bpy.ops.object.shade_auto_smooth(angle=1.2)
    pinned = [m.name for m in cube.modifiers]
    material.fixed_function.enabled = True
    material.fixed_function.shade_model = "SMOOTH"
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    assert [m.name for m in cube.modifiers][:-1] == pinned
    assert vertex_lighting.generated_modifiers(cube) == [cube.modifiers[-1]]
    _vertex_check(result, pixels=40)


def test_per_vertex_default_colour_attribute_is_followed(tmp_path):
    from devtools import vertex_adapter
    scene, cube, material = _startup_cube()
    ff = material.fixed_function
    ff.enabled, ff.color_material, ff.shade_model = True, "AMBIENT_AND_DIFFUSE", "SMOOTH"
    bpy.ops.fixed_function.sync()
    colour_attribute(cube, "A", seed=1)
    colour_attribute(cube, "B", "CORNER", seed=2)
    for name in ("A", "B"):
        cube.data.color_attributes.default_color_name = name
        _vertex_check(vertex_adapter.measure(scene, tmp_path / f"{name}.exr"), pixels=40)
    cube.data.color_attributes["B"].name = "B renamed"
    _vertex_check(vertex_adapter.measure(scene, tmp_path / "renamed.exr"), pixels=40)


@pytest.mark.parametrize("source", ["ATTRIBUTE", "OBJECT"])
def test_per_vertex_nan_colours_read_as_one(tmp_path, source):
    """A NaN in the current colour is 1 at that corner, as the per-pixel
    clamp takes it: the stored colours are finite and as the oracle's."""
    from devtools import vertex_adapter
    scene, cube, material = _startup_cube()
    ff = material.fixed_function
    ff.enabled, ff.color_material, ff.shade_model, ff.color_source = True, "DIFFUSE", "SMOOTH", source
    attribute = colour_attribute(cube, seed=3)
    values = np.empty(len(attribute.data) * 4)
    attribute.data.foreach_get("color", values)
    values[0::12] = np.nan
    attribute.data.foreach_set("color", values)
    cube.color = (float("nan"), -1.0, 5.0, 1.0)
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    assert np.isfinite(result["reference"].corners[0].front).all()
    _vertex_check(result, pixels=40)


@pytest.mark.parametrize("source", ["ATTRIBUTE", "OBJECT"])
def test_per_vertex_infinite_colours_clamp_as_gl(tmp_path, source):
    """-Inf in the current colour is 0 at that corner and +Inf is 1, GL's
    clamp (only a NaN reads as 1): the stored colours, and the Cycles
    render, as the oracle's."""
    from devtools import vertex_adapter
    scene, cube, material = _startup_cube()
    ff = material.fixed_function
    ff.enabled, ff.color_material, ff.shade_model, ff.color_source = True, "DIFFUSE", "SMOOTH", source
    attribute = colour_attribute(cube, seed=4)
    values = np.empty(len(attribute.data) * 4)
    attribute.data.foreach_get("color", values)
    values[0::12], values[5::12] = -np.inf, np.inf
    attribute.data.foreach_set("color", values)
    cube.color = (-float("inf"), float("inf"), 0.5, 1.0)
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    assert np.isfinite(result["reference"].corners[0].front).all()
    _vertex_check(result, pixels=40)


def test_a_uv_map_named_as_the_colour_attribute_renders(tmp_path):
    """A name that is not a colour attribute (the startup Cube's UV map):
    read through an Attribute node, it renders; a Color Attribute node naming
    it crashed Cycles (so the render runs in a process of its own)."""
    import subprocess
    import sys
    from conftest import ROOT
    script = f"""
import sys, tempfile, pathlib
sys.path.insert(0, {str(ROOT)!r})
from devtools import harness
harness.load_extension(pathlib.Path(tempfile.mkdtemp()))
import bpy
bpy.ops.wm.read_homefile()
scene = bpy.context.scene
harness.configure_exact_render(scene, 16, 16)
ff = bpy.data.materials["Material"].fixed_function
ff.enabled, ff.color_material, ff.color_attribute = True, "DIFFUSE", "UVMap"
bpy.ops.fixed_function.sync()
passes, _ = harness.render_passes(scene, pathlib.Path({str(tmp_path / 'uv.exr')!r}))
import numpy as np
print("finite", bool(np.isfinite(harness.combined(passes)).all()))
"""
    env = {k: v for k, v in __import__("os").environ.items() if k != "BLENDER_USER_RESOURCES"}
    result = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=300, env=env)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "finite True" in result.stdout


def test_per_vertex_materials_say_they_keep_the_tree_with_osl(scene):
    _setup, sync, _tree = _modules()
    mat, _sphere = lit_scene(scene, shade_model="SMOOTH")
    scene.cycles.shading_system = True
    report = sync.sync_scene(scene)
    assert any("lit per vertex" in m and "node tree only" in m for m in report.messages), report.messages


def test_per_vertex_beside_a_per_pixel_glcolor_material(scene, tmp_path):
    """The per-vertex oracle shades the per-pixel glColor material of the
    same scene with the colour the render read."""
    from devtools import vertex_adapter
    mat, sphere = lit_scene(scene, size=48, shade_model="SMOOTH")
    sphere.location.x = -1.2
    sphere.scale = (0.6, 0.6, 0.6)
    painted = scenes.ff_material("Painted", color_material="AMBIENT_AND_DIFFUSE")
    other = scenes.add_sphere(scene, painted, location=(1.2, 0.0, 0.0), radius=0.6, segments=24, rings=12,
                              name="Painted")
    colour_attribute(other, seed=7)
    _vertex_check(vertex_adapter.measure(scene, tmp_path / "v.exr"), pixels=100)


@pytest.mark.parametrize("shade_model", ["PIXEL", "SMOOTH"])
def test_a_face_colour_attribute(scene, compare, tmp_path, shade_model):
    from devtools import vertex_adapter
    mat, sphere = lit_scene(scene, shade_model=shade_model, color_material="DIFFUSE")
    colour_attribute(sphere, "Faces", "FACE", seed=9)
    mat.fixed_function.color_attribute = "Faces"
    if shade_model == "PIXEL":
        check(compare(scene))
    else:
        _vertex_check(vertex_adapter.measure(scene, tmp_path / "v.exr"), pixels=100)


def test_a_generated_modifier_turned_off_for_render_is_turned_back_on(scene, tmp_path):
    from devtools import vertex_adapter
    mat, sphere = lit_scene(scene, shade_model="SMOOTH")
    bpy.ops.fixed_function.sync()
    sphere.modifiers[-1].show_render = False
    _vertex_check(vertex_adapter.measure(scene, tmp_path / "v.exr"), pixels=100)
    assert sphere.modifiers[-1].show_render


@pytest.mark.parametrize("shade_model", ["PIXEL", "SMOOTH"])
def test_the_generated_texture_node_is_labelled_texture(shade_model):
    """The README names the node to link a texture into "Texture": the
    node editor shows that label, on Blender's startup Material."""
    bpy.ops.wm.read_homefile()
    material = bpy.data.materials["Material"]
    material.fixed_function.shade_model = shade_model
    material.fixed_function.texture_mode = "MODULATE"
    material.fixed_function.enabled = True
    bpy.ops.fixed_function.sync()
    (node,) = [n for n in material.node_tree.nodes if n.label == "Texture"]
    assert node == texture_node(material) and "Texture Color" in node.inputs

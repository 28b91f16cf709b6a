"""``render.py --check`` on files as users have them: Blender's startup
scene, files in the EXR layout older Blenders write, imported glTF, frames
with nothing to compare, engines and cameras the oracle has no model of,
frames over the bound, and the OSL backend measured on its own image.
Each runs render.py as a process, as a user does."""

import json
import math
import sys
import textwrap

import bpy
import numpy as np
import pytest

from conftest import ROOT
from bl_ext.user_default.fixed_function.addon import compat
from devtools import harness, scenes
from devtools.compare import BOUNDS
from devtools.runs import own_lines, read, run


def _startup(engine="CYCLES", size=(48, 36), render_method="DITHERED"):
    """Blender's startup scene (Cube, Light, Camera, "Material"), with the
    startup Material lit by fixed-function lighting."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    scene.render.engine = engine
    scene.render.resolution_x, scene.render.resolution_y = size
    material = bpy.data.materials["Material"]
    material.surface_render_method = render_method
    material.fixed_function.specular, material.fixed_function.shininess = (1.0, 1.0, 1.0), 12.0
    material.fixed_function.enabled = True
    return scene


def _save(tmp_path, name):
    path = tmp_path / name
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def _checked(tmp_path, path, *args):
    result = run(path, "--check", "-o", tmp_path / "out" / "f.exr", "--json", "-", *args, cwd=tmp_path)
    assert "internal error" not in result.stderr and "Traceback" not in result.stderr, result.stderr
    summary = json.loads(result.stdout) if result.stdout.strip() else None
    return result, summary


# --------------------------------------------------------------------------
# Older files: the single-part EXR layout


@pytest.mark.skipif(not compat.EXR_PARTS, reason="Blender 4.5 writes the interleaved layout only")
def test_both_exr_layouts_read_the_same_passes(tmp_path):
    """A multilayer EXR as one part per pass (5.0's default) and as one part
    of layer.pass.channel channels (``use_exr_interleave``, on in files saved
    by older Blenders) read into the same passes."""
    scene = _startup()
    from devtools import compare
    compare.add_geometry_aovs(scene)
    harness.configure_exact_render(scene, 24, 18)
    layouts = {}
    for interleaved in (False, True):
        scene.render.image_settings.use_exr_interleave = interleaved
        layouts[interleaved], _ = harness.render_passes(scene, tmp_path / f"layout_{interleaved}.exr")
    assert sorted(layouts[True]) == sorted(layouts[False]) and "ViewLayer.Combined" in layouts[True]
    for name, pixels in layouts[False].items():
        assert np.array_equal(layouts[True][name], pixels), name
    assert layouts[True]["ViewLayer.Combined"][..., 3].max() == 1.0  # the cube covers pixels


def test_check_on_a_file_saved_with_the_old_exr_layout(tmp_path):
    """Files saved before Blender 5.0 keep the interleaved EXR layout: their
    check read every pass as one 'part0' and ended in StopIteration."""
    _startup()
    compat.set_exr_interleave(bpy.context.scene.render.image_settings, True)
    result, summary = _checked(tmp_path, _save(tmp_path, "old_layout.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["compared_pixels"] > 200 and frame["compared_materials"] == ["Material"]
    assert frame["max_error"] <= BOUNDS["CYCLES"] and frame["within_bound"]


# --------------------------------------------------------------------------
# Imported glTF: black surfaces, anisotropy


def _gltf_round_trip(tmp_path):
    """The startup scene with a card in front of the cube, made of two faces
    1 mm apart (as imported text is) in a black, fully rough, metallic,
    anisotropic Principled BSDF: exported with Blender's glTF exporter and
    imported back into the startup scene, as an artist's asset comes in."""
    bpy.ops.wm.read_homefile()
    bpy.ops.mesh.primitive_plane_add(size=1.2, location=(3.0, -3.0, 2.4))
    card = bpy.context.object
    card.name = "Card"
    card.rotation_euler = (math.radians(60), 0.0, math.radians(46))
    card.modifiers.new("Thick", "SOLIDIFY").thickness = 0.001
    ink = scenes.new_material("Ink")
    bsdf = ink.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.0, 0.0, 0.0, 1.0)
    bsdf.inputs["Roughness"].default_value = 1.0
    bsdf.inputs["Metallic"].default_value = 1.0
    bsdf.inputs["Anisotropic"].default_value = 0.6
    card.data.materials.append(ink)
    asset = tmp_path / "asset.glb"
    bpy.ops.export_scene.gltf(filepath=str(asset), use_selection=False, export_apply=True)
    bpy.ops.wm.read_homefile()
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    bpy.ops.import_scene.gltf(filepath=str(asset))
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = 64, 48
    return _save(tmp_path, "imported.blend")


def test_check_of_an_imported_gltf_with_a_black_anisotropic_card(tmp_path):
    """A constant-black material renders opaque black, but with the
    comparison's AOVs Cycles let camera rays pass through it (no closure),
    so two layers summed their material numbers: 'IndexError: index 23 is
    out of bounds'.  Now the comparison renders what the render does."""
    path = _gltf_round_trip(tmp_path)
    result, summary = _checked(tmp_path, path, "--materials", "all", "--convert-principled")
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert "Ink" in frame["compared_materials"] and frame["several_pixels"] == 0
    assert frame["max_error"] <= BOUNDS["CYCLES"]
    plain = run(path, "--materials", "all", "--convert-principled", "-o", tmp_path / "plain.exr", cwd=tmp_path)
    assert plain.returncode == 0, plain.stderr
    checked, rendered = read(tmp_path / "out" / "f.exr"), read(tmp_path / "plain.exr")
    covered = checked[..., 3] == 1.0  # the check's film is transparent where nothing is hit
    assert covered.sum() == frame["compared_pixels"] + frame["ambiguous_pixels"]  # the card's pixels too
    assert np.abs(checked - rendered)[covered].max() <= 1e-6  # black where the render is black


# --------------------------------------------------------------------------
# What is compared, and what is not


@pytest.mark.parametrize("engine", ["CYCLES", "FIXED_FUNCTION"])
def test_check_refuses_more_samples_than_it_renders(tmp_path, engine):
    """--check renders one sample at the pixel centres: --samples 4 with it
    is an error before any frame (it would be dropped without a word),
    --samples 1 is what it renders."""
    _startup(engine)
    path = _save(tmp_path, "samples.blend")
    result, summary = _checked(tmp_path, path, "--samples", "4")
    assert result.returncode == 2 and summary is None and not (tmp_path / "out").exists()
    assert "render.py: error: --check renders one sample at pixel centres: leave out --samples 4" in result.stderr
    result, summary = _checked(tmp_path, path, "--samples", "1")
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert summary["settings"]["samples"] == 1 and frame["compared_pixels"] > 100
    assert frame["max_error"] <= BOUNDS[engine]


@pytest.mark.parametrize("engine", ["CYCLES", "FIXED_FUNCTION"])
def test_a_frame_with_nothing_covered_says_nothing_was_compared(tmp_path, engine):
    scene = _startup(engine)
    scene.camera.rotation_euler = (0.0, 0.0, 0.0)  # looking straight down, past the cube
    scene.camera.location = (6.0, 6.0, 6.0)
    result, summary = _checked(tmp_path, _save(tmp_path, "away.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["compared_pixels"] == 0 and frame["max_error"] is None and frame["rms_error"] is None
    assert "frame 1: nothing compared (no covered pixel of a fixed-function material)" in result.stderr
    assert "max error 0.00e+00" not in result.stderr


def test_a_check_names_what_it_compared(tmp_path):
    _startup()
    other = scenes.new_material("Plain")
    bpy.ops.mesh.primitive_plane_add(size=40.0, location=(0.0, 0.0, -1.0))
    bpy.context.object.data.materials.append(other)
    result, summary = _checked(tmp_path, _save(tmp_path, "two.blend"), "--materials", "Material")
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["compared_materials"] == ["Material"] and frame["other_pixels"] > 100
    (line,) = [line for line in result.stderr.splitlines() if line.startswith("frame 1:")]
    assert f"over {frame['compared_pixels']} pixels of 1 material;" in line
    assert f"{frame['other_pixels']} pixels of materials without fixed-function lighting, not compared" in line


@pytest.mark.parametrize("what", ["workbench", "panoramic"])
def test_what_the_oracle_cannot_compare_is_named_and_the_frames_rendered(tmp_path, what):
    scene = _startup()
    if what == "workbench":
        scene.render.engine = "BLENDER_WORKBENCH"
        expected = "the BLENDER_WORKBENCH engine is not compared"
    else:
        scene.camera.data.type = "PANO"
        expected = "camera 'Camera' is panoramic"
    result, summary = _checked(tmp_path, _save(tmp_path, "unchecked.blend"))
    assert result.returncode == 0, result.stderr
    (note,) = [line for line in own_lines(result.stderr) if "--check" in line]
    assert expected in note
    assert summary["check"]["not_checked"] in note and summary["frames"][0]["compared_pixels"] == 0
    assert (tmp_path / "out" / "f.exr").is_file()


def test_the_view_layer_compared_is_one_that_renders(tmp_path):
    """The file's current view layer does not render; the one that does
    leaves out a collection with a second light.  The check compares that
    layer, with its own lights and passes."""
    scene = _startup()
    fill = bpy.data.collections.new("Fill")
    scene.collection.children.link(fill)
    light = bpy.data.objects.new("Fill Light", bpy.data.lights.new("Fill Light", "POINT"))
    light.location = (-3.0, -3.0, 2.0)
    fill.objects.link(light)
    rendering = scene.view_layers.new("Rendering")
    rendering.layer_collection.children["Fill"].exclude = True
    scene.view_layers[0].use = False
    result, summary = _checked(tmp_path, _save(tmp_path, "layers.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["max_error"] <= BOUNDS["CYCLES"] and frame["compared_pixels"] > 200


def test_a_font_in_a_vertex_lit_material_is_left_out_not_failed(tmp_path):
    """A text object in front of the startup Cube, both in the Material lit
    per vertex: the font has no corners to light and renders black, as the
    sync says; the per-vertex oracle read its evaluated mesh as lit corners
    (0.77 off: the frame failed its bound), and now names its pixels."""
    _startup(size=(48, 36))
    material = bpy.data.materials["Material"]
    material.fixed_function.shade_model = "SMOOTH"
    text = bpy.data.objects.new("Title", bpy.data.curves.new("Title", "FONT"))
    text.data.materials.append(material)
    text.location = (-0.5, -1.5, 1.2)
    bpy.context.scene.collection.objects.link(text)
    result, summary = _checked(tmp_path, _save(tmp_path, "font.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["max_error"] <= BOUNDS["CYCLES"] and frame["compared_pixels"] > 100
    assert any("pixels of geometry the per-vertex oracle has no corners of" in n for n in frame["not_compared"])
    assert "'Title' is a font, not a mesh" in "".join(summary["warnings"])


def test_points_without_a_material_are_not_a_failed_shader(tmp_path):
    """A Geometry Nodes modifier adds the startup Cube's vertices as points
    with no material (Blender's default surface writes no AOV, and the
    oracle has no mesh of points): the frame is compared, the points named
    (it was 'not finite: covered pixels no material wrote')."""
    _startup(size=(48, 36))
    tree, group_in, group_out = scenes.geometry_nodes_group("Points")
    points, join = tree.nodes.new("GeometryNodeMeshToPoints"), tree.nodes.new("GeometryNodeJoinGeometry")
    transform = tree.nodes.new("GeometryNodeTransform")
    transform.inputs["Translation"].default_value = (0.0, -2.0, 0.5)
    points.inputs["Radius"].default_value = 0.25
    tree.links.new(group_in.outputs[0], points.inputs["Mesh"])
    tree.links.new(points.outputs[0], transform.inputs[0])
    tree.links.new(group_in.outputs[0], join.inputs[0])
    tree.links.new(transform.outputs[0], join.inputs[0])
    tree.links.new(join.outputs[0], group_out.inputs[0])
    bpy.data.objects["Cube"].modifiers.new("Points", "NODES").node_group = tree
    result, summary = _checked(tmp_path, _save(tmp_path, "points.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["finite"] and frame["max_error"] <= BOUNDS["CYCLES"] and frame["unwritten_pixels"] > 0
    assert any("covered pixels no material wrote" in note for note in frame["not_compared"])


SILENT = """
    # render.py with the startup Material's comparison outputs left out, as
    # a shader that failed to compile writes none: the check must fail.
    import sys
    sys.path.insert(0, {root!r})
    import render
    early = render._early_stop([])
    from devtools import compare, harness
    original = compare.add_geometry_aovs
    def without_material(scene, order=None, silent=()):
        original(scene, order, silent)
        tree = __import__("bpy").data.materials["Material"].node_tree
        for node in [n for n in tree.nodes if n.bl_idname == "ShaderNodeOutputAOV"]:
            tree.nodes.remove(node)
    compare.add_geometry_aovs = without_material
    harness.exit_process(render.main(early=early))
"""


def test_a_material_that_writes_none_of_its_pixels_fails(tmp_path):
    _startup()
    path = _save(tmp_path, "silent.blend")
    script = tmp_path / "silent.py"
    script.write_text(textwrap.dedent(SILENT.format(root=str(ROOT))))
    result = run(path, "--check", "-o", tmp_path / "s.exr", "--json", "-", cwd=tmp_path,
                 command=[sys.executable, str(script)])
    assert result.returncode == 1, result.stderr
    assert "NOT FINITE: 'Material' wrote none of the pixels the oracle sees it cover" in result.stderr
    assert json.loads(result.stdout)["frames"][0]["finite"] is False


def test_hair_curves_in_a_lit_material_are_compared(tmp_path):
    """Hair curves have no mesh for the oracle to read ('Object does not
    have geometry data' left the frame not compared): their pixels are
    shaded at the render's own points like any others."""
    scene = _startup(size=(48, 36))
    hair = bpy.data.hair_curves.new("Hair")
    hair.add_curves([4] * 12)
    points = np.random.default_rng(1).uniform(-1.0, 1.0, (48, 3)) * (1.5, 0.2, 1.0)
    hair.position_data.foreach_set("vector", points.ravel())
    hair.materials.append(bpy.data.materials["Material"])
    curves = bpy.data.objects.new("Hair", hair)
    curves.location = (1.0, -3.0, 1.0)
    scene.collection.objects.link(curves)
    result, summary = _checked(tmp_path, _save(tmp_path, "hair.blend"))
    assert result.returncode == 0 and not own_lines(result.stderr), result.stderr
    (frame,) = summary["frames"]
    assert "comparison_failed" not in frame, frame
    assert frame["max_error"] <= BOUNDS["CYCLES"] and frame["compared_pixels"] > 200, frame


def test_linked_duplicates_are_compared_each_where_it_stands(tmp_path):
    """The oracle reads a mesh its objects share once (a file of 1,900
    linked teapots took minutes) and places each object with its own
    matrix: duplicates moved, turned and scaled unevenly compare within
    the bound."""
    scene = _startup(size=(64, 48))
    cube = bpy.data.objects["Cube"]
    for location, rotation, scale in (((2.5, -1.0, 0.5), (0.3, 0.2, 0.9), (0.4, 1.0, 0.7)),
                                      ((-2.0, 1.5, -0.5), (1.1, -0.4, 0.0), (0.8, 0.3, 1.2))):
        duplicate = cube.copy()
        duplicate.location, duplicate.rotation_euler, duplicate.scale = location, rotation, scale
        scene.collection.objects.link(duplicate)
    result, summary = _checked(tmp_path, _save(tmp_path, "duplicates.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["max_error"] <= BOUNDS["CYCLES"] and frame["compared_pixels"] > 500


# --------------------------------------------------------------------------
# The bound


def _off_by(amount, name="Material"):
    """The startup Material's (or material ``name``'s) generated Base colour
    (emission plus ambient) edited by hand by ``amount`` after its sync,
    which keeps it (the sync writes a value only when its own inputs
    change): a wrong shader."""
    material = bpy.data.materials[name]
    bpy.ops.fixed_function.sync()
    base = next(n for n in material.node_tree.nodes if n.get("_ff_slot") == "Base")
    colour = list(base.inputs[1].default_value)
    colour[0] += amount
    base.inputs[1].default_value = colour


def test_a_cycles_frame_over_the_bound_fails(tmp_path):
    _startup()
    _off_by(5e-4)
    result, summary = _checked(tmp_path, _save(tmp_path, "off.blend"))
    assert result.returncode == 1, result.stderr
    (frame,) = summary["frames"]
    assert frame["within_bound"] is False and 4e-4 < frame["max_error"] < 6e-4
    assert own_lines(result.stderr)[-1] == (f"render.py: error: frame 1 misses the bound 1e-04 "
                                            f"(max error {frame['max_error']:.2e})")
    assert summary["check"]["bound"] == 1e-4 and (tmp_path / "out" / "f.exr").is_file()


@pytest.mark.slow
def test_an_eevee_file_is_held_to_eevees_bound(tmp_path):
    """EEVEE's half-float film: the startup scene measures above Cycles'
    1e-4 and within EEVEE's 2e-3; a shader off by 5e-3 fails.  Its Material
    uses EEVEE's Blended method (an imported alpha-blended glTF's), which
    the lit material leaves for Dithered (Blended writes no render passes:
    'covered pixels no material wrote', 0.88 off)."""
    _startup(engine=compat.EEVEE, render_method="BLENDED")
    path = _save(tmp_path, "eevee.blend")
    result, summary = _checked(tmp_path, path)
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert summary["check"]["bound"] == 2e-3 and 1e-4 < frame["max_error"] <= 2e-3, frame
    _off_by(5e-3)
    result, summary = _checked(tmp_path, _save(tmp_path, "eevee_off.blend"))
    assert result.returncode == 1 and summary["frames"][0]["within_bound"] is False, result.stderr
    assert "misses the bound 2e-03" in own_lines(result.stderr)[-1]


# --------------------------------------------------------------------------
# OSL and per-vertex lighting


PERTURBED = """
    # render.py, with the colour of the render that makes the frame (under
    # OSL, the OSL render; not the SVM render of its shading points) raised
    # by 0.01: a wrong shader the check must see.
    import sys
    sys.path.insert(0, {root!r})
    import render
    early = render._early_stop([])
    from devtools import harness
    original = harness.render_passes
    def perturbed(scene, path):
        passes, seconds = original(scene, path)
        if not path.name.endswith("_points.exr"):
            harness.combined(passes)[..., :3] += 0.01
        return passes, seconds
    harness.render_passes = perturbed
    harness.exit_process(render.main(early=early))
"""


@pytest.mark.parametrize("shading", ["svm", "osl"])
def test_each_backend_is_measured_on_its_own_image(tmp_path, shading):
    """A per-vertex (SMOOTH) material beside a per-pixel one: with OSL the
    frame is the OSL render, and that is the image measured (the SVM render
    of its shading points was measured instead: a wrong OSL shader passed)."""
    _startup()
    bpy.data.materials["Material"].fixed_function.shade_model = "SMOOTH"
    bpy.ops.mesh.primitive_uv_sphere_add(radius=0.6, location=(0.0, -2.0, 1.2))
    pixel = scenes.new_material("Pixel")
    pixel.fixed_function.enabled = True
    bpy.context.object.data.materials.append(pixel)
    path = _save(tmp_path, "vertex.blend")
    result, summary = _checked(tmp_path, path, "--shading", shading)
    assert result.returncode == 0, result.stderr
    assert summary["shading"] == shading.upper() and summary["frames"][0]["max_error"] <= BOUNDS["CYCLES"]
    script = tmp_path / "perturbed.py"
    script.write_text(textwrap.dedent(PERTURBED.format(root=str(ROOT))))
    result = run(path, "--check", "--shading", shading, "-o", tmp_path / "p.exr", "--json", "-", cwd=tmp_path,
                 command=[sys.executable, str(script)])
    assert result.returncode == 1, result.stderr
    assert json.loads(result.stdout)["frames"][0]["max_error"] >= 0.0099


# --------------------------------------------------------------------------
# Blending: pixels through blended surfaces


def _blended_startup(engine="CYCLES", blended="Glass"):
    """The startup scene over an opaque ground plane, with a pane ("Glass",
    Alpha, alpha 0.4) between the camera and the Cube, or the startup
    Material itself blended (the Cube's front and back faces along a ray):
    the surfaces along a ray composited back to front."""
    scene = _startup(engine)
    camera = scene.camera
    glass = scenes.ff_material("Glass", diffuse=(0.3, 0.4, 0.9), alpha=0.4, blend="ALPHA")
    pane = scenes.add_plane(scene, glass, location=tuple(camera.location * 0.55), size=1.5, name="Pane")
    pane.rotation_euler = camera.rotation_euler
    if blended == "Material":
        material = bpy.data.materials["Material"]
        material.fixed_function.alpha, material.fixed_function.blend = 0.4, "ALPHA"
    ground = scenes.ff_material("Ground", diffuse=(0.2, 0.5, 0.3))
    scenes.add_plane(scene, ground, location=(0.0, 0.0, -1.5), size=12.0, name="Ground")
    return scene


@pytest.mark.parametrize("engine, blended", [("CYCLES", "Glass"), ("CYCLES", "Material"),
                                             pytest.param(compat.EEVEE, "Glass", marks=pytest.mark.slow)])
def test_blended_pixels_are_compared_with_the_composite(tmp_path, engine, blended):
    """Where a ray passes a blended surface the frame is the surfaces along
    it composited back to front: a correct frame passes with those pixels
    compared (the shading point's AOVs name one surface of several; EEVEE's
    blended surfaces write none), and a blended colour off by 2e-2 (8e-3
    through alpha 0.4) fails."""
    _blended_startup(engine, blended)
    result, summary = _checked(tmp_path, _save(tmp_path, "blended.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert frame["composited_pixels"] > 100 and blended in frame["compared_materials"], frame
    bound = summary["check"]["bound"]
    assert frame["within_bound"] and frame["max_error"] <= bound, frame
    _off_by(2e-2, blended)
    result, summary = _checked(tmp_path, _save(tmp_path, "blended_off.blend"))
    assert result.returncode == 1 and summary["frames"][0]["within_bound"] is False, result.stderr


@pytest.mark.parametrize("engine", ["CYCLES", pytest.param(compat.EEVEE, marks=pytest.mark.slow)])
def test_a_material_the_alpha_test_discards_whole_shows_what_is_behind(tmp_path, engine):
    """The startup Material at alpha 0.3 under Greater 0.5 over a ground
    plane: the render shows the ground through the Cube, and the check
    compares the ground there, not 'a shading point on none of the check's
    faces' (every pixel the ground covers is compared)."""
    scene = _startup(engine)
    ff = bpy.data.materials["Material"].fixed_function
    ff.alpha, ff.alpha_test, ff.alpha_reference = 0.3, "GREATER", 0.5
    scenes.add_plane(scene, scenes.ff_material("Ground", diffuse=(0.2, 0.5, 0.3)), location=(0.0, 0.0, -1.5),
                     size=12.0, name="Ground")
    result, summary = _checked(tmp_path, _save(tmp_path, "discarded.blend"))
    assert result.returncode == 0, result.stderr
    (frame,) = summary["frames"]
    assert "none of the check's own faces" not in result.stderr, result.stderr
    assert "not compared" not in result.stderr, result.stderr
    assert frame["compared_pixels"] > 1000 and frame["compared_materials"] == ["Ground"], frame

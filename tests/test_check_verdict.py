"""The verdict of ``render.py --check`` (``engine_check.check_frame``
through the Fixed Function engine, ``check.check_frame`` through Cycles):
a correct frame never fails, a wrong one never passes.  The check rasterises the final render's own triangles by
GL's rules (``devtools.fragments``) and compares each covered pixel with
the oracle on every face that may show there: a crease, a face's edge, a
snapped vertex is compared, not failed and not left out; small objects are
compared; the geometry is Blender's evaluation for the render (render
modifier levels and visibility), never the viewport's."""

from __future__ import annotations

import math

import bpy
import numpy as np
import pytest

from devtools import check, engine_check, harness, scenes

BOUND = 1e-4


def _checked(scene, tmp_path, image=None):
    rendered, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.check_frame(scene, rendered if image is None else image, passes)
    return rendered, errors


def _covered(image) -> int:
    return int((image[..., 3] > 0.5).sum())


def _crease_cube():
    """A cube turned 45 degrees under an orthographic camera: the middle
    column's pixel centres lie exactly on the crease between two faces the
    light from the left sees differently."""
    scene = harness.new_scene()
    camera = scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    camera.data.type, camera.data.ortho_scale = "ORTHO", 3.3
    bpy.ops.mesh.primitive_cube_add(size=1.6, rotation=(0.0, 0.0, math.pi / 4))
    bpy.context.active_object.data.materials.append(scenes.ff_material("Surface", diffuse=(0.8, 0.8, 0.8)))
    scenes.add_light(scene, "POINT", location=(-3.0, -2.0, 0.5))
    harness.configure_exact_render(scene, 33, 33)
    scene.render.engine = engine_check.ENGINE
    return scene


def _startup(size=(64, 48), shade_model="PIXEL"):
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    material = bpy.data.materials["Material"]
    material.fixed_function.enabled = True
    material.fixed_function.shade_model = shade_model
    harness.configure_exact_render(scene, *size)
    scene.render.engine = engine_check.ENGINE
    return scene


def test_a_pixel_on_a_crease_is_compared_with_the_face_drawn(ff, tmp_path):
    """The engine draws the crease's pixels with one face, the oracle's ray
    met the other (0.70 apart: the frame failed).  Both faces may show
    there, so each pixel is compared with both, and every covered pixel is
    compared."""
    scene = _crease_cube()
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND, errors["max"]
    assert errors["compared"] == _covered(image) and errors["edge"] >= 11  # the crease's column at least
    assert errors["coverage_differs"] == 0


def test_a_flat_face_lit_per_vertex_is_compared_to_its_edge(ff, tmp_path):
    """GL_FLAT on a sphere of quads and triangles at 48 x 48: a pixel the
    rasteriser's sub-pixel snapping gives the neighbour face was beyond the
    old 1e-4 barycentric margin and failed the frame (1.6e-1)."""
    scene = harness.new_scene()
    scenes.add_camera(scene, location=(0.3, -5.0, 0.8))
    material = scenes.ff_material("Surface", shade_model="FLAT", diffuse=(0.8, 0.5, 0.3), specular=(1.0, 1.0, 1.0),
                                  shininess=20.0)
    scenes.add_sphere(scene, material, segments=24, rings=12, smooth=False)
    scenes.add_light(scene, "POINT", location=(2.0, -3.0, 2.0))
    harness.configure_exact_render(scene, 48, 48)
    scene.render.engine = engine_check.ENGINE
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND, errors["max"]
    assert errors["compared"] == _covered(image) and errors["coverage_differs"] == 0


@pytest.mark.parametrize("shade_model", ["PIXEL", "SMOOTH"])
def test_the_reference_is_the_renders_own_subdivision(ff, tmp_path, shade_model):
    """A Subdivision modifier at level 1 in viewports and 2 in renders: the
    reference was built at level 1, so Per Pixel compared nothing (and
    passed) and Smooth failed at 0.29.  The check's geometry is Blender's
    evaluation for the render."""
    scene = _startup(shade_model=shade_model)
    modifier = bpy.data.objects["Cube"].modifiers.new("Subdivision", "SUBSURF")
    modifier.levels, modifier.render_levels = 1, 2
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND, errors["max"]
    assert errors["compared"] == _covered(image) > 100 and errors["coverage_differs"] == 0


def test_an_object_hidden_in_viewports_with_a_render_only_array_is_compared(ff, tmp_path):
    """Hidden in viewports but rendered, with an Array only in renders: the
    viewport's evaluation has neither, so the check compared no pixel of it
    and passed."""
    scene = _startup()
    cube = bpy.data.objects["Cube"]
    cube.hide_viewport, cube.scale = True, (0.5, 0.5, 0.5)
    array = cube.modifiers.new("Array", "ARRAY")
    array.count, array.show_viewport = 2, False
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND, errors["max"]
    assert errors["compared"] == _covered(image) > 150 and errors["coverage_differs"] == 0


def test_small_objects_are_compared(ff, tmp_path):
    """Spheres a few pixels across: none of their pixels had 8 covered
    neighbours of the same material, so none was compared."""
    scene = harness.new_scene()
    scenes.add_camera(scene, location=(0.0, -12.0, 0.0))
    material = scenes.ff_material("Surface", diffuse=(0.7, 0.6, 0.5), specular=(1.0, 1.0, 1.0), shininess=10.0)
    for number in range(5):
        scenes.add_sphere(scene, material, location=(-2.0 + number, 0.0, 0.0), radius=0.12, segments=12, rings=6,
                          name=f"Bead {number}")
    scenes.add_light(scene, "SUN", location=(1.0, -3.0, 2.0))
    harness.configure_exact_render(scene, 64, 32)
    scene.render.engine = engine_check.ENGINE
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND, errors["max"]
    assert errors["compared"] == _covered(image) >= 10 and errors["materials"] == ["Surface"]


def test_a_wrong_frame_never_passes(ff, tmp_path):
    """A correct frame with one thing wrong at a time fails: one pixel off
    by 1e-3 inside a face, a crease pixel of neither face's colour, one
    covered pixel left empty, one background pixel drawn."""
    scene = _crease_cube()
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND and errors["coverage_differs"] == 0
    covered = image[..., 3] > 0.5
    rows = np.nonzero(covered[:, 16])[0]
    middle = int(rows[len(rows) // 2])
    wrong = image.copy()
    wrong[middle, 10, :3] += 1e-3  # inside the left face
    assert engine_check.check_frame(scene, wrong, {})["max"] >= 9e-4
    wrong = image.copy()
    wrong[middle, 16, :3] = 0.5 * (image[middle, 15, :3] + image[middle, 17, :3])  # on the crease: neither face
    assert engine_check.check_frame(scene, wrong, {})["max"] > 1e-2
    wrong = image.copy()
    wrong[middle, 10] = 0.0
    result = engine_check.check_frame(scene, wrong, {})
    assert result["left_empty"] == 1 and result["coverage_differs"] == 1
    wrong = image.copy()
    wrong[0, 0] = (0.5, 0.5, 0.5, 1.0)
    result = engine_check.check_frame(scene, wrong, {})
    assert result["drawn_on_nothing"] == 1 and result["coverage_differs"] == 1


@pytest.mark.parametrize("shade_model", ["PIXEL", "SMOOTH"])
def test_cycles_check_reads_the_renders_own_evaluation(ff, tmp_path, shade_model):
    """Through Cycles, the same Subdivision (viewport 1, render 2) made the
    Smooth check compare nothing ("not a mesh: it renders black": the
    render's points lay off the viewport's surface), and an object hidden
    in viewports with a render-only Array compared nothing ("no material
    wrote")."""
    for hidden in (False, True):
        scene = _startup(shade_model=shade_model)
        cube = bpy.data.objects["Cube"]
        if hidden:
            cube.hide_viewport, cube.scale = True, (0.5, 0.5, 0.5)
            array = cube.modifiers.new("Array", "ARRAY")
            array.count, array.show_viewport = 2, False
        else:
            modifier = cube.modifiers.new("Subdivision", "SUBSURF")
            modifier.levels, modifier.render_levels = 1, 2
        scene.render.engine = "CYCLES"
        check.configure(scene)
        result = check.check_frame(scene, tmp_path)
        apart = [n for n in result.notes if "on a face's edge or a silhouette" not in n]  # counted, per vertex
        assert not apart, result.notes
        assert result.entry["compared_pixels"] > 0.6 * _covered(result.image) > 50
        assert result.entry["max_error"] <= BOUND


def _linked_duplicates(shared: bool):
    """A smooth sphere and a duplicate scaled (1, 1, 1.3), sharing its mesh
    (a linked duplicate, Alt+D) or with a copy of its own (Shift+D)."""
    scene = harness.new_scene()
    scenes.add_camera(scene, location=(0.0, -7.0, 0.5))
    material = scenes.ff_material("Surface", diffuse=(0.8, 0.6, 0.4), specular=(1.0, 1.0, 1.0), shininess=16.0)
    first = scenes.add_sphere(scene, material, location=(-1.2, 0.0, 0.0), segments=16, rings=8, name="First")
    second = bpy.data.objects.new("Second", first.data if shared else first.data.copy())
    scene.collection.objects.link(second)
    second.location, second.scale = (1.2, 0.0, 0.0), (1.0, 1.0, 1.3)
    scenes.add_light(scene, "POINT", location=(0.5, -3.0, 2.0))
    harness.configure_exact_render(scene, 64, 40)
    return scene


def test_cycles_check_lights_with_its_own_normals(ff, tmp_path):
    """The check read the render's own normal (an AOV), so it could not see
    a wrong one: Cycles interpolates a mesh two objects share in object
    space and scales after, GL scales each corner's normal and then
    interpolates, 1.9e-2 apart at a (1, 1, 1.3) scale, and the check
    passed (1.0e-6).  It now takes the normal of its own faces at the
    render's shading point: the shared mesh's frame is over the bound, the
    same frame with a mesh of its own within it, and the failure names why."""
    errors, notes = {}, {}
    for shared in (True, False):
        scene = _linked_duplicates(shared)
        check.configure(scene)
        result = check.check_frame(scene, tmp_path)
        assert result.entry["compared_pixels"] == _covered(result.image) > 1000, result.notes
        errors[shared], notes[shared] = result.entry["max_error"], result.notes
    assert errors[False] <= BOUND and errors[True] > 1e-2, errors
    assert not notes[False]
    (note,) = notes[True]  # where the node path cannot give GL's normal, the check says why
    assert "of a mesh several objects share, scaled unevenly: Cycles interpolates its normals before" in note


def _terrain(offset: float):
    """A smooth rolling terrain of 8k triangles ``offset`` from the origin
    in x and y, under four point lights a metre above it."""
    scene = harness.new_scene()
    origin = np.array([offset, offset, 0.0])
    scenes.add_camera(scene, location=tuple(origin + (0.0, -9.0, 4.0)), target=tuple(origin))
    material = scenes.ff_material("Ground", diffuse=(0.5, 0.7, 0.3), specular=(0.6, 0.6, 0.6), shininess=30.0)
    ground = scenes.add_plane(scene, material, size=12.0, subdivisions=63, location=tuple(origin))
    points = np.empty(len(ground.data.vertices) * 3)
    ground.data.vertices.foreach_get("co", points)
    points = points.reshape(-1, 3)
    points[:, 2] = 0.4 * np.sin(points[:, 0] * 1.3) * np.cos(points[:, 1] * 0.9)
    ground.data.vertices.foreach_set("co", points.ravel())
    ground.data.update()
    ground.data.shade_smooth()
    for number in range(4):
        scenes.add_light(scene, "POINT", location=tuple(origin + (-4.0 + 2.7 * number, -2.0, 0.8)),
                         name=f"Lamp {number}", quadratic_attenuation=0.5)
    harness.configure_exact_render(scene, 128, 96)
    scene.render.engine = engine_check.ENGINE
    return scene


def test_float32_positions_far_from_the_origin_are_not_a_failure(ff, tmp_path):
    """GL lights in float32: 1,000 from the origin a position is known to
    about 1e-4, which a light a metre away turns into 2e-4 of colour, and
    the frame failed though it is what GL draws.  Each pixel may differ by
    what moving its point by its float32 reach changes (at the origin that
    is nothing measurable: the bound is not loosened there), and a pixel
    off by more still fails."""
    near = _checked(_terrain(0.0), tmp_path)[1]
    assert near["max"] <= BOUND and near["float32_slack"] < 1e-5
    scene = _terrain(1000.0)
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] > BOUND, errors["max"]  # float32's own error, as before
    assert errors["excess"] <= BOUND and errors["compared"] == _covered(image) and not errors["coverage_differs"]
    wrong = image.copy()
    wrong[48, 64, :3] += 5e-3
    assert engine_check.check_frame(scene, wrong, {})["excess"] > BOUND


def test_reading_the_render_evaluation_changes_nothing(ff):
    """The render's evaluation is read by rendering the view layer with a
    render engine of the check's own: afterwards the scene's engine, the
    artist's modifiers and the generated one, and the viewport's
    evaluation are as before."""
    from bl_ext.user_default.fixed_function.nodes import vertex_lighting
    from devtools import evaluation
    scene = _startup(shade_model="SMOOTH")
    scene.render.engine = "CYCLES"
    cube = bpy.data.objects["Cube"]
    modifier = cube.modifiers.new("Subdivision", "SUBSURF")
    modifier.levels, modifier.render_levels = 1, 2
    bpy.ops.fixed_function.sync()
    before = [m.name for m in cube.modifiers]
    assert len(vertex_lighting.generated_modifiers(cube)) == 1
    faces = evaluation.for_render(scene, bpy.context.view_layer,
                                  lambda depsgraph: len(cube.evaluated_get(depsgraph).data.polygons))
    assert faces == 6 * 16  # level 2
    bpy.context.view_layer.update()
    assert scene.render.engine == "CYCLES" and [m.name for m in cube.modifiers] == before
    assert len(cube.evaluated_get(bpy.context.evaluated_depsgraph_get()).data.polygons) == 6 * 4  # level 1


def _hidden_sphere(how: str):
    """The startup scene with a sphere in front of the Cube, sharing its
    Material: a holdout, or with Visibility > Camera off."""
    scene = _startup()
    bpy.ops.mesh.primitive_uv_sphere_add(location=(0.0, -2.0, 1.2), radius=0.8)
    sphere = bpy.context.active_object
    sphere.data.materials.append(bpy.data.materials["Material"])
    if how == "holdout":
        sphere.is_holdout = True
    else:
        sphere.visible_camera = False
    return scene


@pytest.mark.parametrize("how", ["holdout", "camera off"])
def test_holdouts_and_camera_invisible_objects_are_checked_as_blender_defines_them(ff, tmp_path, how):
    """The check's geometry follows Object > Visibility: a camera-invisible
    sphere is not in it (the Cube behind is compared), a holdout hides the
    Cube and is to stay empty.  Both frames failed before (299 and 400
    pixels 'left empty where a face surely shows', 7.3e-1 on the Cube seen
    through the invisible sphere)."""
    scene = _hidden_sphere(how)
    image, errors = _checked(scene, tmp_path)
    assert errors["coverage_differs"] == 0 and errors["max"] <= BOUND, errors
    assert errors["compared"] == _covered(image) > 300
    if how == "holdout":  # the holdout drawn lit over the Cube is a wrong frame
        sphere = bpy.context.active_object
        sphere.is_holdout, sphere.visible_camera = False, False
        without, _errors = _checked(scene, tmp_path / "without")
        sphere.is_holdout, sphere.visible_camera = True, True
        hidden = (image[..., 3] == 0.0) & (without[..., 3] > 0.5)
        assert hidden.sum() > 30
        wrong = image.copy()
        wrong[hidden] = (0.5, 0.5, 0.5, 1.0)
        assert engine_check.check_frame(scene, wrong, {})["drawn_on_nothing"] == hidden.sum()


def _blended(blend="ALPHA", middle_blend=None, size=48):
    """test_blend's planes: two blended over an opaque one, lit by their
    emission alone."""
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from test_blend import layered
    scene = harness.new_scene()
    front, middle = layered(scene, blend, middle_blend=middle_blend, size=size)
    scene.render.engine = engine_check.ENGINE
    return scene, front, middle


@pytest.mark.parametrize("blend, middle_blend, back", [("ALPHA", None, True), ("ADD", "MULTIPLY", True),
                                                       ("PREMULTIPLIED", "ALPHA", True), ("ADD", "ALPHA", False)])
def test_a_blended_frame_is_checked_against_the_composite(ff, tmp_path, blend, middle_blend, back):
    """The engine blends (depth peeling): its blended pixels are compared
    with the oracle's composite of every surface along the ray, not with the
    nearest surface's own colour (correct frames failed at 0.42 to 0.80); an
    Add plane over nothing (alpha 0) is compared, not 'left empty'."""
    scene, _front, _middle = _blended(blend, middle_blend)
    if not back:
        bpy.data.objects.remove(scene.objects["Back"])
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND and errors["coverage_differs"] == 0, errors
    assert errors["compared"] >= _covered(image) and errors["blended"] > 500, errors


def test_a_blended_frame_drawn_opaque_fails(ff, tmp_path):
    """The frame the engine drew before it blended (each plane opaque, the
    front hiding the middle) is wrong, and so is one with a layer left out
    (Blend Layers 1)."""
    scene, front, middle = _blended()
    front.fixed_function.blend = middle.fixed_function.blend = "OPAQUE"
    opaque, _passes, _seconds = engine_check.render(scene, tmp_path / "opaque.exr")
    front.fixed_function.blend = middle.fixed_function.blend = "ALPHA"
    assert engine_check.check_frame(scene, opaque, {})["max"] > 0.1
    scene.fixed_function_render.blend_layers = 1
    one_layer, _passes, _seconds = engine_check.render(scene, tmp_path / "one.exr")
    assert engine_check.check_frame(scene, one_layer, {})["max"] > 0.05


@pytest.mark.parametrize("back", [True, False], ids=["over an opaque plane", "over nothing"])
def test_cycles_check_compares_blended_pixels_with_the_composite(ff, tmp_path, monkeypatch, back):
    """Cycles' transparency: a pixel of one blended plane was compared with
    the plane's own colour (the correct frame failed at 0.12 and 0.15) and
    one where several surfaces wrote the AOVs was left out; both are
    compared with the oracle's composite now.  The same frame with its
    blended pixels drawn as the nearest surface alone fails."""
    from devtools import compare
    scene, _front, _middle = _blended()
    if not back:
        bpy.data.objects.remove(scene.objects["Back"])
    scene.render.engine = "CYCLES"
    bpy.ops.fixed_function.sync()
    result = check.check_frame(scene, tmp_path)
    entry = result.entry
    assert entry["max_error"] <= BOUND and entry["several_pixels"] == 0, (entry, result.notes)
    assert entry["compared_pixels"] > 600 and {"Front", "Middle"} <= set(entry["compared_materials"]), entry
    render = compare.render_with_points

    def opaque(*args, **kwargs):  # the front plane's own colour where it is
        passes, image, seconds = render(*args, **kwargs)
        image = image.copy()
        image[16:32, 10:20, :3] = (0.6, 0.3, 0.1)
        return passes, image, seconds
    monkeypatch.setattr(compare, "render_with_points", opaque)
    assert check.check_frame(scene, tmp_path / "wrong").entry["max_error"] > 0.1


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_a_blended_frame_lit_per_vertex_is_checked_against_the_composite(ff, tmp_path, shade_model):
    """Blended planes lit per vertex by a near point light: each layer of
    the composite is shaded from its corners (they were set apart, not
    compared); the frame lit per pixel instead is wrong."""
    scene, front, middle = _blended()
    for material in (front, middle):
        material.fixed_function.diffuse = (0.6, 0.5, 0.4)
        material.fixed_function.shade_model = shade_model
    scenes.add_light(scene, "POINT", location=(0.3, 0.2, 1.6))
    image, errors = _checked(scene, tmp_path)
    assert errors["max"] <= BOUND and errors["coverage_differs"] == 0, errors
    assert errors["blended"] > 500 and not [n for n in errors["notes"] if "blends" in n], errors
    for material in (front, middle):
        material.fixed_function.shade_model = "PIXEL"
    per_pixel, _passes, _seconds = engine_check.render(scene, tmp_path / "pixel.exr")
    for material in (front, middle):
        material.fixed_function.shade_model = shade_model
    assert engine_check.check_frame(scene, per_pixel, {})["max"] > 1e-3

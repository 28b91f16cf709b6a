"""Fog (OpenGL 2.1 section 3.10) after the colour sum: the plan against GL's
formulas at the exact edges, Cycles' node trees and OSL shader against the
oracle per pixel, per-vertex lighting's fog per fragment, a keyframed fog
rendered with no sync, and a fogless material without one node more."""

import math

import bpy
import numpy as np
import pytest

from devtools import harness, scenes
from devtools.compare import BOUNDS



def fog_scene(scene, mode, coordinate="DEPTH", size=40, **fog):
    """The startup-like lit sphere with the scene's fog set (GL's defaults
    but the ones given)."""
    scenes.add_camera(scene, location=(0.5, -6.0, 1.0), lens=45)
    mat = scenes.ff_material("Surface", model="BLINN_PHONG", ambient=(0.2, 0.15, 0.1), diffuse=(0.8, 0.5, 0.3),
                             specular=(0.9, 0.9, 0.9), shininess=24.0, emission=(0.02, 0.0, 0.03))
    sphere = scenes.add_sphere(scene, mat, segments=24, rings=12)
    scenes.add_light(scene, "POINT", location=(2.0, -2.5, 1.5), name="Point", ambient=(0.1, 0.1, 0.1))
    scenes.add_light(scene, "SUN", location=(0.0, -3.0, 3.0), name="Sun", color=(0.4, 0.4, 0.3))
    ff = scene.fixed_function
    ff.fog_mode, ff.fog_coordinate = mode, coordinate
    ff.fog_color = fog.pop("color", (0.3, 0.45, 0.6))
    for name, value in fog.items():
        setattr(ff, "fog_" + name, value)
    harness.configure_exact_render(scene, size, size)
    return mat, sphere


def check(result):
    assert result["covered"] > 150
    assert result["ambiguous"] < 0.05 * result["covered"]
    assert result["aov_max"] <= BOUNDS["CYCLES"], result["aov_max"]


# The sphere (radius 1) is 5 to 7 from the camera along its axis.
CASES = [("LINEAR", "DEPTH", dict(start=4.5, end=7.5)), ("LINEAR", "RADIAL", dict(start=5.0, end=7.0)),
         ("EXP", "DEPTH", dict(density=0.25)), ("EXP2", "RADIAL", dict(density=0.2))]


@pytest.mark.parametrize("mode, coordinate, fog", CASES)
def test_fog_in_cycles_matches_the_oracle(scene, compare, mode, coordinate, fog):
    fog_scene(scene, mode, coordinate, **fog)
    result = compare(scene, raycast=False)
    print(f"{mode} {coordinate}: aov {result['aov_max']:.2e}")
    check(result)
    image = result["image"][..., :3][result["image"][..., 3] > 0.5]
    assert np.ptp(image, axis=0).max() > 0.05  # fogged, not flat fog colour


def test_fog_edges_start_equals_end_and_density_zero(scene, compare):
    """s = e: the limit of GL's ramp, a step at the end, no NaN; the end
    inside the sphere, so both f = 0 and f = 1 render."""
    fog_scene(scene, "LINEAR", start=5.5, end=5.5)
    result = compare(scene, raycast=False)
    check(result)
    covered = result["image"][..., 3] > 0.5
    fogged = np.all(np.abs(result["image"][..., :3] - (0.3, 0.45, 0.6)) < 1e-5, axis=-1) & covered
    clear = np.any(np.abs(result["image"][..., :3] - (0.3, 0.45, 0.6)) > 1e-3, axis=-1) & covered
    assert fogged.sum() > 20 and clear.sum() > 20 and (fogged | clear).sum() >= covered.sum() - 2 * 48
    scene.fixed_function.fog_mode = "EXP"
    scene.fixed_function.fog_density = 0.0
    foggy = compare(scene, raycast=False)
    check(foggy)
    scene.fixed_function.fog_mode = "NONE"
    clear = compare(scene, raycast=False)
    assert np.abs(foggy["image"] - clear["image"]).max() < 1e-6  # density 0: no fog at all


def test_fogless_materials_get_no_node_more(scene):
    from bl_ext.user_default.fixed_function.nodes import tags
    mat, _sphere = fog_scene(scene, "NONE")
    bpy.ops.fixed_function.sync()
    count = len(tags.generated_nodes(mat.node_tree))
    key = mat["_ff_key"]
    added = {}
    for mode, coordinate in (("LINEAR", "DEPTH"), ("LINEAR", "RADIAL"), ("EXP", "DEPTH"), ("EXP2", "DEPTH")):
        scene.fixed_function.fog_mode, scene.fixed_function.fog_coordinate = mode, coordinate
        added[mode, coordinate] = len(tags.generated_nodes(mat.node_tree)) - count
    print(added)
    # what the settings page says each costs (a specular material: its view axis is there already)
    assert added == {("LINEAR", "DEPTH"): 12, ("LINEAR", "RADIAL"): 10, ("EXP", "DEPTH"): 11, ("EXP2", "DEPTH"): 12}
    scene.fixed_function.fog_mode, scene.fixed_function.fog_coordinate = "NONE", "DEPTH"
    assert len(tags.generated_nodes(mat.node_tree)) == count and mat["_ff_key"] == key


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_per_vertex_fog_per_fragment(scene, tmp_path, shade_model):
    from devtools import vertex_adapter
    mat, _sphere = fog_scene(scene, "LINEAR", size=48, start=4.5, end=7.5)
    mat.fixed_function.shade_model = shade_model
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    print(f"{shade_model}: corners {result['corner_max']:.1e}, render {result['render_max']:.1e}")
    assert result["render_max"] <= BOUNDS["CYCLES"]


def test_keyframed_fog_renders_with_no_sync(assert_frames_exact):
    """Blender's startup scene with a keyframed Linear fog: its numbers are
    driven, so every frame renders its own fog with no sync between."""
    from devtools.scenes import startup
    scene = startup()
    bpy.data.materials["Material"].fixed_function.enabled = True
    ff = scene.fixed_function
    ff.fog_mode = "LINEAR"
    for frame, (start, end, colour) in ((1, (5.0, 12.0, (0.3, 0.45, 0.6))), (3, (8.0, 8.0, (0.9, 0.2, 0.1)))):
        ff.fog_start, ff.fog_end, ff.fog_color = start, end, colour
        for name in ("fog_start", "fog_end", "fog_color"):
            ff.keyframe_insert(name, frame=frame)
    assert_frames_exact(scene)


# --------------------------------------------------------------------------
# The render engine: the fog in the GLSL the plan's codegen writes


def _engine_scene(shade_model, mode, coordinate="DEPTH", **fog):
    scene = harness.new_scene()
    fog_scene(scene, mode, coordinate, **fog)
    bpy.data.materials["Surface"].fixed_function.shade_model = shade_model
    scene.render.resolution_x, scene.render.resolution_y = 120, 90
    harness.configure_exact_render(scene, 120, 90)
    return scene


ENGINE_CASES = CASES + [("LINEAR", "DEPTH", dict(start=5.5, end=5.5)), ("EXP", "DEPTH", dict(density=0.0))]


@pytest.mark.parametrize("mode, coordinate, fog", ENGINE_CASES)
def test_engine_fog_per_pixel_is_the_oracle(ff, tmp_path, mode, coordinate, fog):
    from devtools import engine_check
    scene = _engine_scene("PIXEL", mode, coordinate, **fog)
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.oracle_errors(scene, image, passes)
    print(f"engine {mode} {coordinate} {fog}: max {errors['max']:.2e} over {errors['interior']} interior pixels")
    assert errors["finite"] and errors["interior"] > 1000
    assert errors["max"] <= BOUNDS["FIXED_FUNCTION"]


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
@pytest.mark.parametrize("mode, fog", [("LINEAR", dict(start=4.5, end=7.5)), ("EXP", dict(density=0.25)),
                                       ("EXP2", dict(density=0.2)), ("LINEAR", dict(start=6.5, end=4.5))])
def test_engine_per_vertex_fog_is_mesas(ff, tmp_path, shade_model, mode, fog):
    from devtools import engine_check, mesa_pipeline
    if mesa_pipeline.available() is not None:
        pytest.skip(mesa_pipeline.available())
    scene = _engine_scene(shade_model, mode, **fog)
    image, _passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.mesa_errors(scene, image, mesa_pipeline.context(120, 90))
    print(f"engine {shade_model} {mode} {fog}: max {errors['max']:.2e} over {errors['interior']} interior pixels")
    assert errors["interior"] > (1000 if shade_model == "SMOOTH" else 500)
    assert errors["max"] <= BOUNDS["MESA"]


@pytest.mark.slow
def test_eevee_fog_within_its_bound(scene, compare):
    fog_scene(scene, "EXP2", "DEPTH", density=0.2)
    harness.configure_exact_render(scene, 40, 40, engine="EEVEE")
    scene.render.use_high_quality_normals = True
    result = compare(scene, raycast=False)
    print(f"EEVEE fog: renderer {result['aov_interior_max']:.2e}")
    assert result["covered"] > 150 and result["aov_interior_max"] <= BOUNDS["EEVEE"]


def test_non_finite_fog_settings_read_as_gl_defaults(scene, compare, tmp_path):
    """NaN and Inf set through the Python API: read as GL's defaults (start
    0, end 1, density 1), never a NaN in a render, in Cycles and the engine."""
    from devtools import engine_check
    from bl_ext.user_default.fixed_function.addon import scene_state
    fog_scene(scene, "LINEAR", start=4.5, end=7.5)
    ff = scene.fixed_function
    ff.fog_start, ff.fog_end, ff.fog_density = math.nan, math.inf, math.nan
    params = scene_state.scene_params(scene)
    assert all(math.isfinite(v) for v in (params.fog_start, params.fog_end, params.fog_density))
    check(compare(scene, raycast=False))
    image, passes, _seconds = engine_check.render(scene, tmp_path / "engine.exr")
    errors = engine_check.oracle_errors(scene, image, passes)
    assert errors["finite"] and errors["max"] <= BOUNDS["FIXED_FUNCTION"]


class _Layout:
    """What a panel draws, by property name."""

    def __init__(self):
        self.drawn = []

    def column(self, **_kw):
        return self

    def __getattr__(self, name):  # operator, label, separator...: not recorded
        return lambda *args, **kw: self

    def prop(self, owner, name, **_kw):
        assert hasattr(owner, name), name
        self.drawn.append(name)


def test_panels_show_the_fog_and_alpha_settings_that_apply(scene):
    from types import SimpleNamespace
    from bl_ext.user_default.fixed_function.addon import panels
    mat, sphere = fog_scene(scene, "NONE")
    drawn = {}
    for mode in ("NONE", "LINEAR", "EXP"):
        scene.fixed_function.fog_mode = mode
        layout = _Layout()
        layout.use_property_split = layout.use_property_decorate = False
        panels.SCENE_PT_fixed_function.draw(SimpleNamespace(layout=layout), SimpleNamespace(scene=scene))
        drawn[mode] = {name for name in layout.drawn if name.startswith("fog_")}
    assert drawn == {"NONE": {"fog_mode"},
                     "LINEAR": {"fog_mode", "fog_color", "fog_start", "fog_end", "fog_coordinate"},
                     "EXP": {"fog_mode", "fog_color", "fog_density", "fog_coordinate"}}
    for test, reference in (("NONE", False), ("ALWAYS", False), ("GEQUAL", True)):
        mat.fixed_function.alpha_test = test
        layout = _Layout()
        context = SimpleNamespace(material=mat, object=sphere, scene=scene)
        panels.MATERIAL_PT_fixed_function.draw(SimpleNamespace(layout=layout), context)
        assert {"alpha", "alpha_test", "blend"} <= set(layout.drawn)
        assert ("alpha_reference" in layout.drawn) == reference


def test_a_fogless_untested_key_reads_as_before_fog_existed():
    """The stored build digest of a material without fog or an alpha test
    is the text it had before either existed: a file synced by an earlier
    version is not rebuilt for them."""
    from core.lighting import LightParams, MaterialParams, SceneParams, material_key
    key = material_key(MaterialParams("M"), [LightParams("L")], SceneParams())
    assert key.digest() == (
        "MaterialKey(model='LAMBERT', local_viewer=False, two_sided=False, clamp=True, base=True, "
        "lights=(LightKey(name='L', kind='POINT', space='WORLD', attenuation=False, ambient=False, diffuse=True, "
        "specular=False, model=''),), color_material='NONE', colour_source='', texture='NONE', "
        "separate_specular=False)")
    fogged = material_key(MaterialParams("M", alpha_test="LESS"), [LightParams("L")], SceneParams(fog_mode="EXP"))
    assert fogged.digest().endswith("[fog='EXP', fog_coordinate='DEPTH', alpha_test='LESS']")


@pytest.mark.parametrize("shade_model", ["SMOOTH", "FLAT"])
def test_per_vertex_fog_on_a_one_sided_back_face(scene, tmp_path, shade_model):
    """A one-sided material seen from behind, lit per vertex, in fog: GL
    lights the back face with the front's colours (one-sided lighting).
    The fog's Geometry node once also switched the fragment to the
    two-sided back colour, which one-sided lighting never writes."""
    from devtools import vertex_adapter
    scenes.add_camera(scene, location=(0.3, 6.0, 0.4))  # behind the plane, which faces -Y
    mat = scenes.ff_material("Surface", ambient=(0.3, 0.2, 0.1), diffuse=(0.8, 0.5, 0.3), shade_model=shade_model)
    plane = scenes.add_plane(scene, mat, size=3.0)
    plane.rotation_euler = (math.pi / 2, 0.0, 0.0)
    scenes.add_light(scene, "POINT", location=(1.0, 3.0, 1.0), name="Point", ambient=(0.2, 0.2, 0.2))
    ff = scene.fixed_function
    ff.fog_mode, ff.fog_start, ff.fog_end, ff.fog_color = "LINEAR", 4.0, 9.0, (0.3, 0.45, 0.6)
    harness.configure_exact_render(scene, 32, 32)
    result = vertex_adapter.measure(scene, tmp_path / "v.exr")
    assert result["render_max"] <= BOUNDS["CYCLES"], result["render_max"]

"""Per-pixel speed: what the generated materials leave out of Cycles' work."""

import bpy

from devtools import harness, scenes


def _scene(scene, mat):
    scenes.add_camera(scene)
    scenes.add_sphere(scene, mat, segments=8, rings=4)
    scenes.add_light(scene, "POINT")
    harness.configure_exact_render(scene, 8, 8)


def test_generated_material_is_no_light_source_and_disable_restores_the_artists_setting(scene):
    """A GL-lit surface is not a light: with emission sampling left at Auto,
    Cycles puts every triangle of the emissive material in its light tree."""
    mat = scenes.new_material("Artist")
    mat.cycles.emission_sampling = "FRONT"
    _scene(scene, mat)
    mat.fixed_function.enabled = True
    bpy.ops.fixed_function.sync()
    assert mat.cycles.emission_sampling == "NONE"
    bpy.ops.fixed_function.sync()  # a rebuild keeps what the artist had, not what the sync set
    mat.fixed_function.shininess = 3.0
    mat.fixed_function.specular = (1.0, 1.0, 1.0)
    bpy.ops.fixed_function.sync()
    assert mat.cycles.emission_sampling == "NONE"
    mat.fixed_function.enabled = False
    bpy.ops.fixed_function.sync()
    assert mat.cycles.emission_sampling == "FRONT"
    mat.fixed_function.enabled = True
    bpy.ops.fixed_function.sync()
    assert mat.cycles.emission_sampling == "NONE"

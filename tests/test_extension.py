"""The package builds and validates with Blender's own tool, installs from its
zip, and registers and unregisters cleanly, again and again."""

import tomllib

import bpy
import pytest

from conftest import ROOT, WORKDIR
from devtools import harness

MODULE = harness.MODULE


def test_manifest_contract():
    manifest = tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert manifest["schema_version"] == "1.0.0"
    assert manifest["id"] == "fixed_function"
    assert manifest["blender_version_min"] == "4.5.0"  # 4.5 LTS, the oldest tested
    assert manifest["license"] == ["SPDX:GPL-3.0-or-later"]


def test_installed_from_the_zip_and_enabled(ff):
    assert ff.__name__ == MODULE
    assert str(WORKDIR) in ff.__file__
    assert MODULE in bpy.context.preferences.addons
    assert hasattr(bpy.ops.fixed_function, "sync")


def test_imports_inside_the_package_are_relative():
    for path in ROOT.glob("**/*.py"):
        if any(part in path.parts for part in ("tests", "examples", "bench", "devtools", ".venv")):
            continue
        text = path.read_text()
        assert "import fixed_function" not in text and "from fixed_function" not in text, path


def test_register_unregister_repeatedly(scene):
    for _ in range(3):
        bpy.ops.preferences.addon_disable(module=MODULE)
        assert not hasattr(bpy.types.Scene, "fixed_function")
        assert not hasattr(bpy.types, "FIXED_FUNCTION_OT_sync")
        bpy.ops.preferences.addon_enable(module=MODULE)
        assert hasattr(bpy.types.Material, "fixed_function")
        assert hasattr(bpy.types, "MATERIAL_PT_fixed_function")
    assert bpy.ops.fixed_function.sync() == {"FINISHED"}


@pytest.mark.parametrize("owner, props", [
    ("scene", dict(global_ambient=(0.2, 0.2, 0.2), local_viewer=False, two_sided=False, clamp=True)),
    ("material", dict(enabled=False, model="BLINN_PHONG", ambient=(0.2,) * 3, diffuse=(0.8,) * 3,
                      specular=(0.0,) * 3, emission=(0.0,) * 3, shininess=0.0)),
    ("light", dict(ambient=(0.0,) * 3, diffuse=(1.0,) * 3, specular=(1.0,) * 3, constant_attenuation=1.0,
                   linear_attenuation=0.0, quadratic_attenuation=0.0, spot_exponent=0.0, space="WORLD")),
])
def test_public_properties_have_gl_defaults(scene, owner, props):
    target = {"scene": lambda: scene, "material": lambda: bpy.data.materials.new("M"),
              "light": lambda: bpy.data.lights.new("L", "SPOT")}[owner]()
    ff = target.fixed_function
    for name, default in props.items():
        value = getattr(ff, name)
        value = tuple(round(v, 6) for v in value) if hasattr(value, "__len__") and not isinstance(value, str) else value
        assert value == (tuple(round(v, 6) for v in default) if isinstance(default, tuple) else default), name


def test_panels_and_add_menu_are_registered():
    for name in ("MATERIAL_PT_fixed_function", "DATA_PT_fixed_function_light", "SCENE_PT_fixed_function",
                 "NODE_MT_fixed_function_add"):
        assert hasattr(bpy.types, name), name
    from bl_ext.user_default.fixed_function.addon import panels
    assert panels.draw_add_menu in bpy.types.NODE_MT_add._dyn_ui_initialize()


def test_a_package_blender_refuses_fails_its_install(tmp_path):
    """A manifest asking for a later Blender: 4.5 prints its error and
    returns {'FINISHED'}, so the harness checks the module is enabled."""
    source = tmp_path / "too_new"
    source.mkdir()
    manifest = (ROOT / "blender_manifest.toml").read_text()
    manifest = manifest.replace('id = "fixed_function"', 'id = "ff_too_new"')
    (source / "blender_manifest.toml").write_text(
        manifest.replace('blender_version_min = "4.5.0"', 'blender_version_min = "99.0.0"'))
    (source / "__init__.py").write_text("def register():\n    pass\n\n\ndef unregister():\n    pass\n")
    built = harness.run_extension_tool("build", "--source-dir", str(source), "--output-dir", str(tmp_path))
    assert built.returncode == 0, built.stdout + built.stderr
    with pytest.raises(RuntimeError, match="ff_too_new not enabled"):
        harness.install_zip(next(tmp_path.glob("ff_too_new-*.zip")), "bl_ext.user_default.ff_too_new")

"""The extension is built with Blender's tool and installed from its zip into
a throw-away user folder before bpy is first imported, exactly as an
artist's Blender would load it."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402

WORKDIR = Path(tempfile.mkdtemp(prefix="ff-tests-"))
FF = harness.load_extension(WORKDIR)

import bpy  # noqa: E402

from devtools.compare import compare_render  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: EEVEE and long sweeps (run with -m slow)")


@pytest.fixture
def ff():
    return FF


@pytest.fixture
def scene():
    return harness.new_scene()


@pytest.fixture
def no_auto_sync(ff):
    """Take the add-on's update handler out, so nothing but drivers can act."""
    from bl_ext.user_default.fixed_function.addon import handlers
    bpy.app.handlers.depsgraph_update_post.remove(handlers.on_depsgraph_update)
    yield
    bpy.app.handlers.depsgraph_update_post.append(handlers.on_depsgraph_update)


@pytest.fixture
def render(tmp_path):
    """render(scene) -> (passes, seconds), to a fresh EXR in tmp_path."""
    counter = iter(range(10_000))

    def _render(scene):
        return harness.render_passes(scene, tmp_path / f"render{next(counter)}.exr")

    return _render


#: Per-pixel checks that also run with the OSL backend in the default run
#: (files, or file::test); every other comparison runs there under -m slow.
OSL_BY_DEFAULT = ("test_scenes.py", "test_stress.py", "test_osl.py",
                  "test_drivers.py::test_moving_light_and_camera_needs_no_sync",
                  "test_real_scenes.py::test_startup_scene_enable_and_switch_models")


def pytest_collection_modifyitems(config, items):
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is None or callspec.params.get("backend") != "osl":
            continue
        name = item.nodeid.split("/")[-1].split("[")[0]
        if not any(name == wanted or name.split("::")[0] == wanted for wanted in OSL_BY_DEFAULT):
            item.add_marker(pytest.mark.slow)


@pytest.fixture(params=["svm", "osl"])
def backend(request):
    """Which Cycles shading system the comparison renders with: SVM (the
    node tree) or OSL (the generated shader, ``nodes/osl.py``)."""
    return request.param


@pytest.fixture
def compare(tmp_path, backend):
    """compare(scene) -> errors of the add-on's render against the oracle
    (see devtools.compare); a render with NaN or Inf fails at once.  With
    the OSL backend the scene renders with Open Shading Language on the CPU
    and the scene's fixed-function materials must have their OSL shader."""
    counter = iter(range(10_000))

    def _compare(scene, raycast: bool = True):
        if backend == "osl":
            if scene.render.engine != "CYCLES":
                pytest.skip("OSL is a Cycles backend")
            scene.cycles.shading_system = True
        result = compare_render(scene, tmp_path / f"compare{next(counter)}.exr", raycast)
        assert result["finite"], (f"render has NaN or Inf, or {result['unwritten_pixels']} covered pixels "
                                  "no material wrote (a shader that failed to compile)")
        if backend == "osl" and len(bpy.data.scenes) == 1:  # (a material shared with an SVM scene has none)
            managed, with_osl = _osl_materials()
            assert with_osl or all("_ff_osl_skipped" in m for m in managed), \
                "the OSL backend was not used, and the materials do not say why"
        return result

    return _compare


def _osl_materials() -> tuple[list, list]:
    """The file's own fixed-function materials the OSL shader covers (a
    linked one is read, not rebuilt; glColor, textures and per-vertex
    lighting keep the node tree), and those of them with their OSL shader."""
    from bl_ext.user_default.fixed_function.nodes import material as material_tree, osl
    ff = lambda m: m.fixed_function
    managed = [m for m in bpy.data.materials if m.library is None and material_tree.has_generated(m)
               and ff(m).color_material == "NONE" and ff(m).texture_mode == "NONE"
               and ff(m).shade_model == "PIXEL"]  # the shader covers these
    return managed, [m for m in managed if any(n.get("_ff_slot") == osl.SCRIPT_SLOT
                                               for n in material_tree.generated_nodes(m.node_tree))]

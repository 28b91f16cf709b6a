"""The extension is built with Blender's tool and installed from its zip into
a throw-away user folder, exactly as an artist's Blender would load it,
once the collected tests have imported bpy: a run of the bpy-free tests
alone (``make test-bpy-free``: ``tests/test_plan.py``,
``tests/test_engine_core.py``...) imports no Blender and installs nothing.  The user folder is chosen before anything
imports bpy, as Blender reads it then."""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402
from devtools.compare import BOUNDS  # noqa: E402

WORKDIR = Path(tempfile.mkdtemp(prefix="ff-tests-"))
if "PYTEST_XDIST_WORKER" in os.environ:  # each worker process its own user folder (xdist's -n)
    os.environ["BLENDER_USER_RESOURCES"] = str(WORKDIR / "user")
os.environ.setdefault("BLENDER_USER_RESOURCES", str(WORKDIR / "user"))
#: Modules a test module can import with no Blender.
BPY_FREE = {"core", "oracle", "conftest", "devtools.harness", "devtools.mesa_gl", "devtools.compare"}


def orthonormal_error(matrix) -> float:
    """How far a pose's rotation is from orthonormal (navigation's tests)."""
    r = np.asarray(matrix, float)[:3, :3]
    return float(np.abs(r.T @ r - np.eye(3)).max())


def stand_in_event(kind: str, value: str = "PRESS", x: int = 0, y: int = 0, shift: bool = False, alt: bool = False):
    """An object with the attributes of Blender's event that navigation reads."""
    import types
    return types.SimpleNamespace(type=kind, value=value, mouse_region_x=x, mouse_region_y=y, shift=shift, alt=alt)


def installed():
    """The extension, built and installed on first use."""
    return harness.load_extension(WORKDIR)


def _needs_blender(path: Path) -> bool:
    """Whether a test module imports, at its top, anything that needs the
    extension installed first (bpy, the extension, Blender-side tools)."""
    import ast
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0:
            modules = [f"{node.module}.{alias.name}" for alias in node.names]
        else:
            continue
        for module in modules:
            root = module.split(".")[0]
            if root in ("bpy", "bl_ext", "mathutils") or (root == "devtools" and module not in BPY_FREE) or \
                    root.startswith("test_"):
                return True
    return False


def pytest_collectstart(collector):
    if isinstance(collector, pytest.Module) and _needs_blender(Path(collector.path)):
        installed()


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: EEVEE and long sweeps (run with -m slow)")


@pytest.fixture
def ff():
    return installed()


@pytest.fixture
def scene(ff):
    return harness.new_scene()


@pytest.fixture
def no_auto_sync(ff):
    """Take the add-on's update handler out, so nothing but drivers can act."""
    import bpy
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
#: ...but for these, whose OSL compile alone takes many seconds.
OSL_SLOW = ("test_stress.py::test_150_lights_in_one_material",)


def pytest_collection_modifyitems(config, items):
    for item in items:
        callspec = getattr(item, "callspec", None)
        if callspec is None or callspec.params.get("backend") != "osl":
            continue
        name = item.nodeid.split("/")[-1].split("[")[0]
        if name in OSL_SLOW or not any(name == wanted or name.split("::")[0] == wanted for wanted in OSL_BY_DEFAULT):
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
    import bpy
    from devtools.compare import compare_render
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
    import bpy
    from bl_ext.user_default.fixed_function.nodes import material as material_tree, osl
    def ff(m):
        return m.fixed_function

    managed = [m for m in bpy.data.materials if m.library is None and material_tree.has_generated(m)
               and ff(m).color_material == "NONE" and ff(m).texture_mode == "NONE"
               and ff(m).shade_model == "PIXEL"]  # the shader covers these
    return managed, [m for m in managed if any(n.get("_ff_slot") == osl.SCRIPT_HOLDER
                                               for n in material_tree.generated_nodes(m.node_tree))]


@pytest.fixture
def animation_errors(tmp_path, monkeypatch):
    """Render a scene's frame range with bpy.ops.render.render(animation=True)
    and no sync, asserting none runs; each frame's max error against the
    oracle at that frame, and the images."""

    def _errors(scene) -> tuple[list[float], list]:
        import bpy
        import oracle
        from bl_ext.user_default.fixed_function.addon import sync
        from devtools import oracle_adapter
        from devtools.compare import add_geometry_aovs, aov_inputs, aov_surface
        ref = oracle_adapter.oracle_scene(scene)
        add_geometry_aovs(scene, ref.blender_materials)
        scene.render.filepath = str(tmp_path / "frame_####")
        bpy.context.view_layer.update()  # the edits above are synced before the render, not during it
        calls = []
        original = sync._sync
        with monkeypatch.context() as patch:  # counted during the render only
            patch.setattr(sync, "_sync", lambda *a: calls.append(a) or original(*a))
            bpy.ops.render.render(animation=True, scene=scene.name)
        assert calls == []
        errors, images = [], []
        for frame in range(scene.frame_start, scene.frame_end + 1):
            scene.frame_set(frame)
            passes = harness.read_exr_passes(tmp_path / f"frame_{frame:04d}.exr")
            ref = oracle_adapter.oracle_scene(scene)
            surface = aov_surface(passes, oracle)
            colour, texture = aov_inputs(passes)
            shaded = oracle.shade_surface(surface, ref.materials, ref.lights_per_material, ref.scene,
                                          ref.camera.matrix, colour=colour, texture=texture)
            image = harness.combined(passes)
            use = surface.hit & ~shaded.ambiguous
            assert use.sum() > 50, (frame, int(use.sum()), int(surface.hit.sum()), int(shaded.ambiguous.sum()))
            errors.append(float(np.abs(image[..., :3].reshape(-1, 3) - shaded.colour).max(axis=-1)[use].max()))
            images.append(image)
        return errors, images

    return _errors


@pytest.fixture
def assert_frames_exact(animation_errors):
    """Frames 1 to 3 of a scene synced once on frame 1, rendered with no
    sync: each exact, and the animation visible."""

    def _assert(scene) -> None:
        import bpy
        scene.frame_start, scene.frame_end = 1, 3
        scene.frame_set(1)
        bpy.ops.fixed_function.sync()
        errors, images = animation_errors(scene)
        assert max(errors) <= BOUNDS["CYCLES"], errors
        assert np.abs(images[0] - images[2]).max() > 0.2

    return _assert

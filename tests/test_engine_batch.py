"""The engine from the batch command and in Blender's interface: render.py
--engine FIXED_FUNCTION as a separate process (frames, --check, --samples),
the panels shown for it, and its registration."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import bpy
import numpy as np

from conftest import ROOT
from devtools import harness
from devtools.compare import BOUNDS

RENDER = [sys.executable, str(ROOT / "render.py")]
ENGINE = "FIXED_FUNCTION"


def _run(*args, cwd):
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    return subprocess.run([*RENDER, *map(str, args)], cwd=cwd, capture_output=True, text=True, timeout=300,
                          env=env)


def _read(path):
    import OpenImageIO as oiio
    return np.asarray(oiio.ImageBuf(str(path)).get_pixels(oiio.FLOAT))


def test_render_py_renders_frames_with_the_engine_and_checks_them(tmp_path):
    """A fly-through (camera keyframes) frame by frame with no sync, each
    frame within 1e-4 of the oracle at the pixel centres."""
    result = _run("flythrough", "--engine", ENGINE, "--frames", "1-3", "--check", "--resolution", "64x64",
                  "--format", "exr", "-o", "out/f_#", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["engine"] == ENGINE and [f["frame"] for f in summary["frames"]] == [1, 2, 3]
    assert all(f["max_error"] <= BOUNDS["FIXED_FUNCTION"] and f["interior_pixels"] > 1000 and f["finite"]
               for f in summary["frames"])
    assert all(0.0 < f["rms_error"] <= f["max_error"] and f["compared_materials"] for f in summary["frames"])
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["f_1.exr", "f_2.exr", "f_3.exr"]
    assert not np.array_equal(_read(tmp_path / "out" / "f_1.exr"), _read(tmp_path / "out" / "f_3.exr"))


def test_samples_antialias_from_the_command_line(tmp_path):
    one = _run("example", "--engine", ENGINE, "--resolution", "48x48", "--format", "exr", "-o", "one",
               cwd=tmp_path)
    four = _run("example", "--engine", ENGINE, "--resolution", "48x48", "--samples", "4", "--format", "exr",
                "-o", "four", "--json", "-", cwd=tmp_path)
    assert one.returncode == 0 and four.returncode == 0, one.stderr + four.stderr
    assert json.loads(four.stdout)["settings"]["samples"] == 4
    aliased, smooth = _read(tmp_path / "one.exr"), _read(tmp_path / "four.exr")
    difference = np.abs(smooth - aliased)[..., :3].max(axis=-1)
    assert (difference > 0.05).sum() > 20  # edges: the sphere's outline, the spot's cone
    assert np.mean(difference < 0.01) > 0.8  # smooth regions: about the same


def test_blenders_panels_are_shown_for_the_engine_and_given_back(ff, scene):
    from bl_ext.user_default.fixed_function.addon.engine import settings
    wanted = ("RENDER_PT_format", "RENDER_PT_frame_range", "RENDER_PT_output", "RENDER_PT_color_management",
              "RENDER_PT_opengl_film", "DATA_PT_lens", "DATA_PT_camera", "DATA_PT_EEVEE_light", "DATA_PT_spot",
              "EEVEE_MATERIAL_PT_context_material", "MATERIAL_PT_viewport", "OBJECT_PT_visibility",
              "DATA_PT_vertex_colors", "DATA_PT_uv_texture")
    for name in wanted:
        panel = getattr(bpy.types, name)
        engines = getattr(panel, "COMPAT_ENGINES", None)
        assert engines is None or ENGINE in engines, name
    assert "RENDER_PT_eevee_sampling" not in {p.__name__ for p in settings.compatible_panels()}
    assert ENGINE in {getattr(engine, "bl_idname", None) for engine in bpy.types.RenderEngine.__subclasses__()}
    scene.render.engine = ENGINE
    assert scene.render.engine == ENGINE
    bpy.ops.preferences.addon_disable(module=harness.MODULE)
    try:
        assert all(ENGINE not in getattr(getattr(bpy.types, n), "COMPAT_ENGINES", ()) for n in wanted)
        assert not hasattr(bpy.types.Scene, "fixed_function_render")
    finally:
        bpy.ops.preferences.addon_enable(module=harness.MODULE)
    assert ENGINE in bpy.types.RENDER_PT_format.COMPAT_ENGINES


def test_what_the_engine_does_not_draw_is_in_the_json(ff, tmp_path):
    """A file with motion blur and depth of field, rendered by the engine
    through render.py at one sample (which draws neither): each is one
    warning on standard error and in the JSON's warnings, once for the
    job."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    scene.render.use_motion_blur = True
    bpy.data.objects["Camera"].data.dof.use_dof = True
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "settings.blend"))
    result = _run("settings.blend", "--engine", ENGINE, "--frames", "1-2", "--resolution", "32x24", "-o",
                  "out/f_#", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    warnings = json.loads(result.stdout)["warnings"]
    for line in ("Motion blur: one sample draws the frame's instant, nothing blurred (raise Samples to draw it)",
                 "Camera 'Camera' has depth of field: one sample sees through the lens's centre, everything in "
                 "focus (raise Samples to draw it)"):
        assert warnings.count(line) == 1, warnings
        assert result.stderr.count(f"warning: {line}") == 1, result.stderr

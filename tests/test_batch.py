"""The batch command, run as a user runs it: a separate process on real
files, with its output files, JSON summary, messages and exit status."""

import json
import os
import signal
import subprocess
import sys
import time

import bpy
import numpy as np
import pytest

from conftest import ROOT
from devtools import harness, scenes

RENDER = [sys.executable, str(ROOT / "render.py")]


def run(*args, cwd, timeout=300):
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    return subprocess.run([*RENDER, *map(str, args)], cwd=cwd, capture_output=True, text=True,
                          timeout=timeout, env=env)


def read(path):
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(str(path))
    return np.asarray(buf.get_pixels(oiio.FLOAT))


@pytest.fixture
def saved_blend(tmp_path, scene):
    """A .blend with a Principled material ('Paint'), a second one
    ('Other'), a camera and a spot, saved without the add-on enabled on it."""
    scenes.add_camera(scene, location=(0.0, -6.0, 1.0))
    paint = bpy.data.materials.new("Paint")
    bsdf = paint.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.2, 0.4, 0.8, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.3
    other = bpy.data.materials.new("Other")
    scenes.add_sphere(scene, paint, segments=24, rings=12)
    scenes.add_plane(scene, other, location=(0.0, 2.0, 0.0), size=6.0).rotation_euler = (1.5708, 0.0, 0.0)
    scenes.add_light(scene, "SPOT", location=(1.0, -3.0, 2.0), spot_size=0.9, quadratic_attenuation=0.05)
    scene.render.engine = "CYCLES"
    scene.render.resolution_x = scene.render.resolution_y = 48
    scene.frame_start, scene.frame_end = 1, 4
    path = tmp_path / "job.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def test_example_scene_to_png_with_check_and_json(tmp_path):
    result = run("phong_vs_blinn", "--check", "--resolution", "96x48", "-o", "out/pvb", "--json", "summary.json",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    (frame,) = summary["frames"]
    assert frame["max_error"] <= 1e-4 and frame["finite"]
    assert "max error" in result.stdout
    image = read(tmp_path / "out" / "pvb.png")
    assert image.shape == (48, 96, 4) and image[..., :3].max() > 0.5


def test_blend_file_frame_range_with_principled_conversion(tmp_path, saved_blend):
    result = run(saved_blend, "--materials", "Paint", "--convert-principled", "--frames", "1-3", "--check",
                 "--format", "exr", "-o", tmp_path / "frames/f_##", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout[result.stdout.index("{"):])
    assert summary["materials"] == ["Paint"] and [f["frame"] for f in summary["frames"]] == [1, 2, 3]
    assert all(f["max_error"] <= 1e-4 for f in summary["frames"])
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["f_01.exr", "f_02.exr", "f_03.exr"]
    assert "3/3" in result.stderr  # the progress bar
    image = read(tmp_path / "frames" / "f_01.exr")
    # the converted diffuse is the base colour: blue dominates the lit sphere
    centre = image[20:28, 20:28, :3].mean(axis=(0, 1))
    assert centre[2] > centre[0] * 1.5


def test_preset_by_name(tmp_path, saved_blend):
    result = run(saved_blend, "--preset", "gold", "-o", tmp_path / "gold", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert sorted(json.loads(result.stdout[result.stdout.index("{"):])["materials"]) == ["Other", "Paint"]
    assert (tmp_path / "gold.png").is_file()


@pytest.mark.parametrize("args, message", [
    (["missing.blend"], "no such file: missing.blend"),
    (["nonsense_example"], "unknown example 'nonsense_example'"),
    (["example", "--materials", "Nope"], "no material named 'Nope'"),
    (["example", "--preset", "unobtainium"], "unknown material preset 'unobtainium'"),
    (["example", "-o", "/proc/no/such/dir/f"], "cannot write to /proc/no/such/dir"),
])
def test_clear_one_line_errors(tmp_path, args, message):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2
    lines = [line for line in result.stderr.splitlines() if line.startswith("render.py: error:")]
    assert len(lines) == 1 and message in lines[0], result.stderr


def test_scene_without_camera(tmp_path, scene):
    scenes.add_sphere(scene, bpy.data.materials.new("M"), segments=8, rings=4)
    path = tmp_path / "nocam.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    result = run(path, cwd=tmp_path)
    assert result.returncode == 2 and "has no camera" in result.stderr


def test_interrupted_run_keeps_frames_and_resumes(tmp_path, saved_blend):
    out = tmp_path / "anim"
    proc = subprocess.Popen([*RENDER, str(saved_blend), "--frames", "1-40", "-o", str(out / "f_####")],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("*.png"))) < 3:  # glob of a missing folder is empty
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted after" in err and "--skip-existing" in err
    kept = sorted(p.name for p in out.glob("*.png"))
    assert 3 <= len(kept) < 40
    result = run(saved_blend, "--frames", "1-6", "--skip-existing", "-o", out / "f_####", "--json", "-",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    frames = json.loads(result.stdout[result.stdout.index("{"):])["frames"]
    skipped = {f["frame"] for f in frames if f.get("skipped")}
    assert skipped == {int(name[2:6]) for name in kept if int(name[2:6]) <= 6}
    assert len(list(out.glob("*.png"))) >= 6


def test_principled_conversion_mapping(ff):
    from bl_ext.user_default.fixed_function.core.presets import from_principled, preset
    smooth = from_principled((0.2, 0.4, 0.8, 1.0), 0.5, 0.0)
    assert smooth.diffuse == (0.2, 0.4, 0.8) and smooth.specular == (1.0, 1.0, 1.0) and smooth.shininess == 128.0
    rough = from_principled((1.0, 1.0, 1.0), 0.5, 1.0)
    assert rough.specular == (0.0, 0.0, 0.0) and rough.shininess == 1.0
    mid = from_principled((1.0, 0.0, 0.0), 0.5, 0.5)
    assert mid.shininess == pytest.approx(2 / 0.0625 - 2) and mid.ambient == (0.25, 0.0, 0.0)
    assert preset("Brass").shininess == pytest.approx(27.897, abs=1e-3)
    assert preset("red_rubber").diffuse == (0.5, 0.4, 0.4)

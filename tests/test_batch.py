"""The batch command, run as a user runs it: render.py (and the shipped
``blender -c fixed_function`` command, as far as the bpy module can run
it) as a separate process on real files, with its output files, JSON
summary, messages and exit status."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
import uuid
from pathlib import Path

import bpy
import numpy as np
import pytest

from conftest import ROOT
from devtools import harness, scenes
from devtools.compare import BOUNDS
from devtools.interrupt import RENDERING_LINE
from devtools.runs import CLI_STUB, RENDER, own_lines, read, render_interrupted_at, run

@pytest.fixture
def saved_blend(tmp_path, scene):
    """A .blend with a Principled material ('Paint'), a second one
    ('Other'), a camera and a spot, saved without the add-on enabled on it,
    with Blender's default render settings otherwise (the factory startup's)."""
    scenes.add_camera(scene, location=(0.0, -6.0, 1.0))
    paint = scenes.new_material("Paint")
    bsdf = paint.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.2, 0.4, 0.8, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.3
    other = scenes.new_material("Other")
    scenes.add_sphere(scene, paint, segments=24, rings=12)
    scenes.add_plane(scene, other, location=(0.0, 2.0, 0.0), size=6.0).rotation_euler = (1.5708, 0.0, 0.0)
    scenes.add_light(scene, "SPOT", location=(1.0, -3.0, 2.0), spot_size=0.9, quadratic_attenuation=0.05)
    scene.render.engine = "CYCLES"
    scene.render.resolution_x = scene.render.resolution_y = 48
    scene.frame_start, scene.frame_end = 1, 4
    path = tmp_path / "job.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


@pytest.fixture
def white_blend(tmp_path):
    """Blender's startup scene as it comes (AgX, 4096 adaptive samples,
    denoising), Cycles, with the cube's "Material" a pure GL emission of 1."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    material = bpy.data.materials["Material"]
    ff = material.fixed_function
    ff.ambient, ff.diffuse, ff.emission = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0)
    ff.enabled = True
    path = tmp_path / "white.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


# --------------------------------------------------------------------------
# Output a program can read


def test_json_on_standard_output_is_all_it_carries(tmp_path):
    result = run("lambert", "--check", "--resolution", "24x24", "--frames", "1-2", "-o", "out/l",
                 "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)  # nothing but the JSON: no STATUS, Info: or Saved: lines
    assert [f["frame"] for f in summary["frames"]] == [1, 2]
    assert "max error" in result.stderr and "2/2" in result.stderr


# --------------------------------------------------------------------------
# Fixed-function render settings


def test_fixed_function_render_settings_by_default(tmp_path, white_blend):
    result = run(white_blend, "--resolution", "32x32", "-o", "out/gl.png", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    settings = json.loads(result.stdout)["settings"]
    assert settings == {"engine": "CYCLES", "samples": 1, "adaptive_sampling": False, "denoising": False,
                        "max_bounces": 0, "persistent_data": True, "view_transform": "Standard", "look": "None"}
    cube = read(tmp_path / "out" / "gl.png")[12:20, 12:20, :3]
    assert cube.min() == 1.0  # GL's white, as GL shows it
    kept = run(white_blend, "--resolution", "32x32", "--keep-render-settings", "--samples", "1",
               "-o", "out/kept.png", "--json", "-", cwd=tmp_path)
    assert kept.returncode == 0, kept.stderr
    settings = json.loads(kept.stdout)["settings"]
    assert settings["view_transform"] == "AgX" and settings["denoising"] and settings["samples"] == 1
    assert read(tmp_path / "out" / "kept.png")[12:20, 12:20, :3].max() < 0.85  # AgX's white


def test_default_settings_sample_pixel_centres_as_the_check_does(tmp_path):
    """One sample at each pixel centre: the default render is the oracle-checked one."""
    plain = run("example", "--resolution", "64x48", "-o", "plain.png", cwd=tmp_path)
    checked = run("example", "--resolution", "64x48", "--check", "-o", "checked.png", cwd=tmp_path)
    assert plain.returncode == 0 and checked.returncode == 0, plain.stderr + checked.stderr
    a, b = read(tmp_path / "plain.png"), read(tmp_path / "checked.png")
    covered = b[..., 3] == 1.0
    assert covered.sum() > 1000
    assert np.abs(a[..., :3] - b[..., :3])[covered].max() <= 1.01 / 255


def test_render_settings_operator_and_panel_note(scene):
    from bl_ext.user_default.fixed_function.addon import render_settings
    assert render_settings.colour_note(scene) == "The AgX view transform will change GL colours"
    assert bpy.ops.fixed_function.render_settings() == {"FINISHED"}
    cycles = scene.cycles
    assert (cycles.samples, cycles.use_adaptive_sampling, cycles.use_denoising, cycles.max_bounces) == (1, False,
                                                                                                      False, 0)
    assert cycles.pixel_filter_type == "BOX" and cycles.filter_width == pytest.approx(0.01)
    assert scene.render.use_persistent_data and scene.view_settings.view_transform == "Standard"
    assert render_settings.colour_note(scene) is None
    bpy.ops.fixed_function.render_settings(samples=16)
    assert cycles.samples == scene.eevee.taa_render_samples == 16 and cycles.filter_width == 1.0
    scene.view_settings.exposure = 1.0
    assert render_settings.colour_note(scene) == "Exposure 1 will change GL colours"
    assert _scene_panel(scene)[:3] == [("operator", "fixed_function.sync"),
                                       ("operator", "fixed_function.render_settings"),
                                       ("label", "Exposure 1 will change GL colours")]  # then the sync's report
    scene.view_settings.exposure = 0.0
    assert ("label", "Exposure 1 will change GL colours") not in _scene_panel(scene)


def _scene_panel(scene):
    """What Scene > Fixed Function draws besides its properties (a stand-in
    layout records it)."""
    from types import SimpleNamespace

    from bl_ext.user_default.fixed_function.addon import panels

    class Layout:
        def __init__(self):
            self.drawn = []

        def prop(self, *_args, **_kw):
            pass

        def operator(self, idname, **_kw):
            self.drawn.append(("operator", idname))

        def label(self, text="", **_kw):
            self.drawn.append(("label", text))

        def column(self, **_kw):
            return self

    layout = Layout()
    panels.SCENE_PT_fixed_function.draw(SimpleNamespace(layout=layout), SimpleNamespace(scene=scene))
    return layout.drawn


# --------------------------------------------------------------------------
# Every failure is one line and a status


@pytest.mark.parametrize("args, message", [
    (["missing.blend"], "no such file: missing.blend"),
    (["nonsense_example"], "unknown example 'nonsense_example'"),
    (["example", "--materials", "Nope"], "no rendered material named 'Nope'"),
    (["example", "--preset", "unobtainium"], "unknown material preset 'unobtainium'"),
    (["example", "-o", "/proc/no/such/dir/f"], "cannot write to /proc/no/such/dir"),
    (["example", "--json", "/proc/no/such/dir/s.json"], "cannot write the JSON summary to /proc/no/such/dir"),
    (["example", "--samples", "0"], "argument --samples: expected a whole number from 1 to 16777216, got '0'"),
    (["example", "--samples", "16777217"], "expected a whole number from 1 to 16777216, got '16777217'"),
    (["some.json"], "not a .blend file: some.json"),
    (["example", "-o", "q.jpg"], "--output q.jpg: .jpg is not a format this job writes (it writes .png or .exr)"),
    (["example", "--frames", "3-1"], "expected frames such as 1-24, 7 or 1-3,5 (each range START <= END), got '3-1'"),
    (["example", "--frames", "1,,2"], "expected frames such as 1-24, 7 or 1-3,5"),
    (["example", "-o", "f.exr", "--format", "png"], "--output f.exr ends in .exr but --format is png"),
    (["example", "--check", "--keep-render-settings"], "--check renders with its own settings"),
])
def test_clear_one_line_errors(tmp_path, args, message):
    result = run(*args, cwd=tmp_path)
    assert result.returncode == 2
    (line,) = own_lines(result.stderr)
    assert line.startswith("render.py: error:") and message in line, result.stderr
    assert "Traceback" not in result.stderr
    assert not list(tmp_path.rglob("*.png"))  # found before anything rendered


@pytest.mark.parametrize("names", ["", ",", " ", " , "])
def test_an_empty_material_list_is_an_error(tmp_path, names):
    result = run("example", "--materials", names, cwd=tmp_path)
    assert result.returncode == 2 and own_lines(result.stderr) == [
        f"render.py: error: argument --materials: expected 'all' or comma-separated material names, got {names!r} "
        "(--help lists the options)"], result.stderr


def test_materials_lights_only_the_named_ones(tmp_path, saved_blend):
    """--materials Paint on a file whose "Other" is already lit (a pure
    red emission): Other renders with its own shading, as the JSON says."""
    bpy.ops.wm.open_mainfile(filepath=str(saved_blend))
    ff = bpy.data.materials["Other"].fixed_function
    ff.ambient, ff.diffuse, ff.emission = (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)
    ff.enabled = True
    lit = tmp_path / "lit.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(lit))
    every = run(lit, "-o", "all.png", "--json", "-", cwd=tmp_path)
    only = run(lit, "--materials", "Paint", "-o", "paint.png", "--json", "-", cwd=tmp_path)
    assert every.returncode == 0 and only.returncode == 0, every.stderr + only.stderr
    assert json.loads(every.stdout)["materials"] == ["Other", "Paint"]
    assert json.loads(only.stdout)["materials"] == ["Paint"]
    assert own_lines(only.stderr) == ["render.py: note: not named in --materials, rendered with their own shading: "
                                      "'Other'"]
    corner = (slice(0, 6), slice(0, 6), slice(0, 3))  # the plane behind the sphere
    assert np.all(read(tmp_path / "all.png")[corner] == (1.0, 0.0, 0.0))  # its fixed-function red
    assert not np.any(np.all(read(tmp_path / "paint.png")[corner] == (1.0, 0.0, 0.0), axis=-1))


def test_scene_without_camera(tmp_path, scene):
    scenes.add_sphere(scene, scenes.new_material("M"), segments=8, rings=4)
    path = tmp_path / "nocam.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    result = run(path, cwd=tmp_path)
    assert result.returncode == 2 and own_lines(result.stderr) == ["render.py: error: scene 'Scene' has no camera"]


def test_a_scene_camera_that_is_not_a_camera_object(tmp_path):
    """The startup scene with an empty as its camera (Blender lets any
    object be one; 5.2.3 crashes rendering through it): one line, status 2."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    empty = bpy.data.objects.new("Viewpoint", None)
    empty.matrix_world = scene.camera.matrix_world
    scene.collection.objects.link(empty)
    scene.camera = empty
    path = tmp_path / "viewpoint.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    result = run(path, "--check", cwd=tmp_path)
    assert result.returncode == 2 and own_lines(result.stderr) == [
        "render.py: error: scene 'Scene' has the empty 'Viewpoint' as its camera, not a camera object"], result.stderr


def test_a_later_frame_that_cannot_be_written(tmp_path, saved_blend):
    (tmp_path / "out" / "f_0002.png").mkdir(parents=True)  # a folder where frame 2 goes
    result = run(saved_blend, "--frames", "1-3", "-o", "out/f", "--json", "summary.json", cwd=tmp_path)
    assert result.returncode == 2
    assert own_lines(result.stderr) == ["render.py: error: cannot write frame 2 to out/f_0002.png: it is a folder"]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["f_0001.png", "f_0002.png"]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert [f["frame"] for f in summary["frames"]] == [1] and "cannot write frame 2" in summary["error"]


def test_a_run_leaves_nothing_in_the_temporary_folder(tmp_path, saved_blend):
    """The job's own temporary folder (--check's renders) and Blender's
    session folder go when it ends: --list, a render and a check (the
    extension's user folder is a cached one, see test_farm.py)."""
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    for args in (["--list"], [saved_blend, "-o", "out/f"], ["lambert", "--check", "--resolution", "16x16"]):
        result = run(*args, cwd=tmp_path, env={"TMPDIR": str(temporary)})
        assert result.returncode == 0, result.stderr
        assert not list(temporary.iterdir()), args


def test_negative_frames_are_frames(tmp_path, saved_blend):
    result = run(saved_blend, "--frames", "-2-0", "-o", "out/f_####", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["f_-0001.png", "f_-0002.png", "f_0000.png"]


def _as_a_terminal_starts_it():
    """A terminal's foreground job starts with SIGINT at its default, also
    where pytest itself runs with SIGINT ignored (started in the background
    of a script), whose children would inherit the ignore."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.parametrize("point, line", [
    *((p, "render.py: interrupted before the first frame; nothing was written")
      for p in ("start", "handlers", "bpy", "install", "installed", "open")),
    ("frame", "render.py: interrupted after 1 of 100000 frames; finished frames are kept "
              "(rerun with --skip-existing to resume)")])
def test_ctrl_c_at_any_moment_is_one_line_and_130(tmp_path, saved_blend, point, line):
    """The job sends itself SIGINT at each point of start-up and rendering
    (devtools/interrupt.py, so no timing decides it): before its handlers
    (render.py's first line, the first milliseconds), before bpy's import,
    inside the extension's install (whose own handler swallows the signal),
    after it, after opening the file, after the first frame."""
    env = {**os.environ, "FF_RENDER_CACHE": str(tmp_path / "cache")}  # a fresh install
    proc = subprocess.Popen([*render_interrupted_at(point), str(saved_blend), "--frames", "1-100000",
                             "-o", str(tmp_path / "f_######")], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=env, preexec_fn=_as_a_terminal_starts_it)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert own_lines(err) == [line], err
    assert out == "" and "Traceback" not in err and "INTERRUPT\n" not in err


def test_a_signal_at_the_first_instant_ends_the_job(tmp_path, saved_blend):
    """SIGINT sent the moment the process exists, held (blocked, as a parent
    may start it) until render.py's first line has its handlers in: it ends
    the job (it waited blocked forever, and one arriving unblocked before
    the handlers raised a KeyboardInterrupt, or was lost where the parent
    ignored SIGINT)."""
    def blocked():
        _as_a_terminal_starts_it()
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})

    proc = subprocess.Popen([*RENDER, str(saved_blend), "--frames", "1-100000", "-o", str(tmp_path / "f_######")],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=blocked)
    proc.send_signal(signal.SIGINT)  # Popen returns once the child has started render.py's interpreter
    try:
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    assert proc.returncode == 130, err
    assert own_lines(err) == ["render.py: interrupted before the first frame; nothing was written"], err
    assert out == "" and "Traceback" not in err


def test_second_ctrl_c_stops_inside_a_long_frame(tmp_path, saved_blend):
    bpy.ops.wm.open_mainfile(filepath=str(saved_blend))
    bpy.context.scene.cycles.use_adaptive_sampling = False
    bpy.context.scene.cycles.samples = 1 << 20  # minutes
    slow = tmp_path / "slow.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(slow))
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    proc = subprocess.Popen([*render_interrupted_at("rendering"), str(slow), "--keep-render-settings", "-o",
                             str(tmp_path / "out" / "f"), "--json", "-"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "TMPDIR": str(temporary)})
    lines: list[str] = []
    rendering = threading.Event()

    def read_stderr():
        for line in proc.stderr:
            lines.append(line)
            if line == RENDERING_LINE:  # the frame's render began
                rendering.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    try:
        assert rendering.wait(timeout=180), "".join(lines)[-3000:]  # however long start-up takes when busy
        time.sleep(1.0)  # inside Cycles' render of the frame
        proc.send_signal(signal.SIGINT)
        time.sleep(0.3)
        start = time.time()
        proc.send_signal(signal.SIGINT)
        out = proc.stdout.read()
        proc.wait(timeout=60)
        stopped = time.time() - start
    finally:
        if proc.poll() is None:  # a failed run leaves no render of minutes behind
            proc.kill()
            proc.wait()
    reader.join(timeout=10)
    err = "".join(lines)
    assert proc.returncode == 130 and stopped < 10.0, err  # at once, not after the frame's minutes
    assert own_lines(err) == ["render.py: interrupted after 0 of 1 frames; finished frames are kept "
                              "(rerun with --skip-existing to resume)"]
    assert json.loads(out)["interrupted"] and not list((tmp_path / "out").iterdir())  # no partial frame
    assert not [p.name for p in temporary.iterdir() if p.name.startswith("ff-batch-")]  # its folder went too


def test_interrupted_run_keeps_frames_and_resumes(tmp_path, saved_blend):
    out = tmp_path / "anim"
    proc = subprocess.Popen([*RENDER, str(saved_blend), "--frames", "1-400", "-o", str(out / "f_####")],
                            cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(out.glob("*.png"))) < 3:  # glob of a missing folder is empty
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "interrupted after" in err and "--skip-existing" in err
    kept = sorted(p.name for p in out.glob("*.png"))
    assert 3 <= len(kept) < 400 and not list(out.glob(".*"))  # whole frames only
    result = run(saved_blend, "--frames", "1-6", "--skip-existing", "-o", out / "f_####", "--json", "-",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    frames = json.loads(result.stdout)["frames"]
    skipped = {f["frame"] for f in frames if f.get("skipped")}
    assert skipped == {int(name[2:6]) for name in kept if int(name[2:6]) <= 6}
    assert len(list(out.glob("*.png"))) >= 6


# --------------------------------------------------------------------------
# --check


def _saved_small(scene, path):
    """The scene saved as a 64 x 32 Cycles file."""
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = 64, 32
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


@pytest.fixture
def mixed_blend(tmp_path, scene):
    """A fixed-function sphere beside an object with no material at all and
    a Principled plane, under a 1000 W point light (whose Cycles light on
    those two is far above 1), and a zero-scale object."""
    scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    scenes.add_sphere(scene, scenes.ff_material("Lit"), location=(-0.8, 0.0, 0.0), segments=16, rings=8)
    scenes.add_sphere(scene, None, location=(1.2, 0.0, 0.0), segments=16, rings=8, name="Bare")
    scenes.add_plane(scene, scenes.new_material("Plain"), location=(0.0, 3.0, 0.0),
                     size=8.0).rotation_euler = (1.5708, 0.0, 0.0)
    scenes.add_sphere(scene, scenes.ff_material("Flat"), location=(0.0, 0.0, 1.0), name="Zero").scale = (0, 0, 0)
    scenes.add_light(scene, "POINT", location=(0.0, -2.0, 1.0)).data.energy = 1000.0
    return _saved_small(scene, tmp_path / "mixed.blend")


def test_check_counts_materials_without_fixed_function_apart(tmp_path, mixed_blend):
    result = run(mixed_blend, "--materials", "Lit,Flat", "--check", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    (frame,) = json.loads(result.stdout)["frames"]
    assert frame["finite"] and frame["max_error"] <= BOUNDS["CYCLES"] and frame["unwritten_pixels"] == 0
    assert frame["other_pixels"] > 500  # the bare sphere and the Principled plane, not compared
    assert "pixels of materials without fixed-function lighting, not compared" in result.stderr


def test_check_fails_when_a_frame_is_not_finite(tmp_path):
    """A NaN in the rendered image (put there: Cycles drops non-finite
    samples itself) makes --check exit 1, with every frame still written."""
    script = tmp_path / "nan_render.py"
    script.write_text(textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(ROOT)!r})
        import render
        early = render._early_stop([])
        from devtools import harness
        original = harness.render_passes
        def with_nan(scene, path):
            passes, seconds = original(scene, path)
            harness.combined(passes)[3, 5, 0] = float("nan")
            return passes, seconds
        harness.render_passes = with_nan
        harness.exit_process(render.main(early=early))
    """))
    result = run("lambert", "--check", "--resolution", "16x16", "--frames", "1-2", "-o", "out/f", "--json", "-",
                 cwd=tmp_path, command=[sys.executable, str(script)])
    assert result.returncode == 1, result.stderr
    assert own_lines(result.stderr) == ["render.py: error: not finite (NaN or Inf, or a material that wrote none "
                                        "of its pixels) in frames 1, 2"]
    assert [f["finite"] for f in json.loads(result.stdout)["frames"]] == [False, False]
    assert len(list((tmp_path / "out").iterdir())) == 2


# --------------------------------------------------------------------------
# Paths as Blender means them


def test_output_paths_as_blender_means_them(tmp_path, saved_blend):
    result = run(saved_blend, "--frames", "1-2", "-o", "out/fixed.png", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["fixed_0001.png", "fixed_0002.png"]
    result = run(saved_blend, "-o", "out/still.exr", cwd=tmp_path)  # the format from the extension
    assert result.returncode == 0 and read(tmp_path / "out" / "still.exr").dtype == np.float32


def test_blend_relative_paths_and_skip_existing(tmp_path, saved_blend):
    folder = f"ff-batch-{uuid.uuid4().hex[:8]}"  # '//' read as '/' would make /<folder>
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    args = ("--frames", "1-2", "-o", f"//{folder}/f_##", "--json", f"//{folder}/summary.json")
    try:
        first = run(saved_blend, *args, cwd=elsewhere)
        again = run(saved_blend, *args, "--skip-existing", cwd=elsewhere)
        assert not Path("/", folder).exists()
    finally:
        if Path("/", folder).is_dir():
            for p in Path("/", folder).iterdir():
                p.unlink()
            Path("/", folder).rmdir()
    assert first.returncode == 0 and again.returncode == 0, first.stderr + again.stderr
    beside = saved_blend.parent / folder
    assert sorted(p.name for p in beside.iterdir()) == ["f_01.png", "f_02.png", "summary.json"]
    frames = json.loads((beside / "summary.json").read_text())["frames"]
    assert [f.get("skipped") for f in frames] == [True, True] and frames[0]["path"] == str(beside / "f_01.png")
    assert not list(elsewhere.iterdir())


# --------------------------------------------------------------------------
# The shipped command


def test_shipped_command_from_the_zip_alone(tmp_path, saved_blend):
    """No checkout: a folder with the zip, the .blend and Blender."""
    package = harness.build_zip(tmp_path / "dist")
    stub = tmp_path / "blender_c.py"
    stub.write_text(textwrap.dedent(CLI_STUB))
    blender = [sys.executable, "-I", str(stub), str(tmp_path / "user"), str(package)]
    result = run(saved_blend, "--frames", "1-2", "--materials", "Paint", "--convert-principled", "-o", "out/f.png",
                 "--json", "-", cwd=tmp_path, command=blender)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["materials"] == ["Paint"] and summary["settings"]["samples"] == 1
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["f_0001.png", "f_0002.png"]
    bad = run(saved_blend, "--samples", "0", cwd=tmp_path, command=blender)
    assert bad.returncode == 2 and own_lines(bad.stderr, "fixed_function:") == [
        "fixed_function: error: argument --samples: expected a whole number from 1 to 16777216, got '0' "
        "(--help lists the options)"]
    assert "--keep-render-settings" in run("--help", cwd=tmp_path, command=blender).stdout


# --------------------------------------------------------------------------
# Everything the scene renders


@pytest.fixture
def instanced_blend(tmp_path, scene):
    """Materials only evaluation or an instance renders: "GN Mat" (green) by
    a Geometry Nodes Set Material on the left cube, "Inst Mat" (blue) on a
    plane in a collection the scene holds only as an instance, on the
    right; "Glow" (an Emission, no Principled BSDF) on a small sphere."""
    scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    scenes.add_light(scene, "SUN", location=(0.0, -5.0, 0.0))

    def principled(name, colour):
        material = scenes.new_material(name)
        bsdf = material.node_tree.nodes["Principled BSDF"]
        bsdf.inputs["Base Color"].default_value = (*colour, 1.0)
        bsdf.inputs["Roughness"].default_value = 1.0  # matte: no highlight
        return material

    cube = scenes.add_plane(scene, principled("Base", (1.0, 0.0, 0.0)), location=(-1.2, 0.0, 0.0), size=1.6)
    cube.rotation_euler = (1.5708, 0.0, 0.0)
    tree, group_in, group_out = scenes.geometry_nodes_group("Set")
    set_material = tree.nodes.new("GeometryNodeSetMaterial")
    set_material.inputs["Material"].default_value = principled("GN Mat", (0.0, 0.8, 0.0))
    tree.links.new(group_in.outputs[0], set_material.inputs["Geometry"])
    tree.links.new(set_material.outputs[0], group_out.inputs[0])
    cube.modifiers.new("GN", "NODES").node_group = tree
    props = bpy.data.collections.new("Props")  # not in the scene: only instanced
    plane = scenes.add_plane(scene, principled("Inst Mat", (0.0, 0.0, 0.8)), size=1.6, name="Prop")
    scene.collection.objects.unlink(plane)
    props.objects.link(plane)
    plane.rotation_euler = (1.5708, 0.0, 0.0)
    empty = bpy.data.objects.new("Props instance", None)
    empty.instance_type, empty.instance_collection = "COLLECTION", props
    empty.location = (1.2, 0.0, 0.0)
    scene.collection.objects.link(empty)
    glow = scenes.new_material("Glow")
    tree = glow.node_tree
    tree.nodes.remove(tree.nodes["Principled BSDF"])
    tree.links.new(tree.nodes.new("ShaderNodeEmission").outputs[0], tree.nodes["Material Output"].inputs[0])
    scenes.add_sphere(scene, glow, location=(0.0, 0.0, 1.2), radius=0.2, segments=8, rings=4)
    return _saved_small(scene, tmp_path / "instanced.blend")


def test_materials_reached_through_geometry_nodes_and_instances(tmp_path, instanced_blend):
    everything = run(instanced_blend, "--json", "-", "-o", "all.png", cwd=tmp_path)
    assert everything.returncode == 0, everything.stderr
    assert json.loads(everything.stdout)["materials"] == ["Base", "GN Mat", "Glow", "Inst Mat"]
    result = run(instanced_blend, "--materials", "GN Mat,Inst Mat,Glow", "--convert-principled", "--check",
                 "-o", "out.png", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["materials"] == ["GN Mat", "Inst Mat", "Glow"] and summary["not_converted"] == ["Glow"]
    assert own_lines(result.stderr) == ["render.py: note: no Principled BSDF in 'Glow': its fixed-function "
                                        "colours are unchanged"]
    (frame,) = summary["frames"]
    assert frame["max_error"] <= BOUNDS["CYCLES"] and frame["finite"] and frame["other_pixels"] == 0
    image = read(tmp_path / "out.png")
    left, right = image[8:24, 6:26, :3].mean(axis=(0, 1)), image[8:24, 38:58, :3].mean(axis=(0, 1))
    assert left[1] > 2 * max(left[0], left[2]) and right[2] > 2 * max(right[0], right[1])  # converted colours


def test_materials_linked_from_a_library_are_left_as_they_are(tmp_path, scene):
    scenes.add_sphere(scene, scenes.new_material("Shared"), segments=8, rings=4, name="Ball")
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "library.blend"))
    scene = harness.new_scene()
    scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    with bpy.data.libraries.load(str(tmp_path / "library.blend"), link=True) as (_source, linked):
        linked.objects = ["Ball"]
    scene.collection.objects.link(linked.objects[0])
    scenes.add_sphere(scene, scenes.new_material("Local"), location=(1.5, 0.0, 0.0), segments=8, rings=4)
    scene.render.engine = "CYCLES"
    scene.render.resolution_x = scene.render.resolution_y = 16
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "shot.blend"))
    result = run(tmp_path / "shot.blend", "--convert-principled", "-o", "out/f", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert own_lines(result.stderr) == [
        "render.py: note: linked from a library, lit as the library has them: 'Shared [library.blend]'"]
    assert json.loads(result.stdout)["not_converted"] == []


REOPEN_AND_SYNC = """
    # A fresh Blender (the extension installed as render.py installs it)
    # opens the file and syncs, as an artist reopening it would.
    import json, pathlib, sys, tempfile
    sys.path.insert(0, {root!r})
    from devtools import harness
    harness.load_extension(pathlib.Path(tempfile.mkdtemp(prefix="ff-reopen-")))
    import bpy
    from bl_ext.user_default.fixed_function.addon import sync
    bpy.ops.wm.open_mainfile(filepath=sys.argv[1])
    bpy.ops.fixed_function.sync()
    print("MESSAGES " + json.dumps(sync.last_report.messages))
"""


def test_what_a_file_cannot_render_right_is_said_after_reopening(tmp_path):
    """The startup scene lit per vertex with OSL on, a text object in a
    vertex-lit material and a glColor material: the sync's lines (the font
    renders black; three materials keep the node tree with OSL) are said
    again after save and reopen, by the Sync operator and by render.py,
    whose JSON lists them (they vanished: only a module-level cache kept
    them, and the OSL lines never reached a batch run)."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = 32, 24
    scene.cycles.shading_system = True
    material = bpy.data.materials["Material"]
    material.fixed_function.shade_model = "SMOOTH"
    material.fixed_function.enabled = True
    lettering = scenes.ff_material("Lettering", shade_model="SMOOTH")
    text = bpy.data.objects.new("Title", bpy.data.curves.new("Title", "FONT"))
    text.data.materials.append(lettering)
    text.location = (0.0, -1.5, 1.2)
    scene.collection.objects.link(text)
    scenes.add_sphere(scene, scenes.ff_material("Painted", color_material="AMBIENT_AND_DIFFUSE"),
                      location=(0.0, -2.0, -1.0), radius=0.4, segments=8, rings=4)
    from bl_ext.user_default.fixed_function.addon import sync
    first = sync.sync_scene(scene, verify=True)
    expected = [m for m in sync.sync_scene(scene).messages]
    assert any("'Title' is a font, not a mesh" in m for m in expected), expected
    assert sum(m.endswith("node tree only") for m in expected) == 3, expected
    assert first.messages == expected
    path = tmp_path / "messages.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    script = tmp_path / "reopen.py"
    script.write_text(textwrap.dedent(REOPEN_AND_SYNC.format(root=str(ROOT))))
    reopened = run(path, cwd=tmp_path, command=[sys.executable, str(script)])
    assert reopened.returncode == 0, reopened.stderr
    (line,) = [line for line in reopened.stdout.splitlines() if line.startswith("MESSAGES ")]
    assert json.loads(line.removeprefix("MESSAGES ")) == expected
    result = run(path, "--shading", "file", "-o", "out/f.png", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["shading"] == "OSL" and summary["warnings"] == expected
    assert [line for line in own_lines(result.stderr) if line.startswith("render.py: warning: ")] == [
        f"render.py: warning: {message}" for message in expected]


def test_principled_conversion_mapping(ff):
    from core.presets import from_principled, preset
    smooth = from_principled((0.2, 0.4, 0.8, 1.0), 0.5, 0.0)
    assert smooth.diffuse == (0.2, 0.4, 0.8) and smooth.specular == (1.0, 1.0, 1.0) and smooth.shininess == 128.0
    rough = from_principled((1.0, 1.0, 1.0), 0.5, 1.0)
    assert rough.specular == (0.0, 0.0, 0.0) and rough.shininess == 1.0
    mid = from_principled((1.0, 0.0, 0.0), 0.5, 0.5)
    assert mid.shininess == pytest.approx(2 / 0.0625 - 2) and mid.ambient == (0.25, 0.0, 0.0)
    assert preset("Brass").shininess == pytest.approx(27.897, abs=1e-3)
    assert preset("red_rubber").diffuse == (0.5, 0.4, 0.4)


def test_example_scene_to_png_with_check_and_json(tmp_path):
    result = run("phong_vs_blinn", "--check", "--resolution", "96x48", "-o", "out/pvb", "--json", "summary.json",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    (frame,) = summary["frames"]
    assert frame["max_error"] <= BOUNDS["CYCLES"] and frame["finite"]
    assert "max error" in result.stderr
    image = read(tmp_path / "out" / "pvb.png")
    assert image.shape == (48, 96, 4) and image[..., :3].max() > 0.5


def test_blend_file_frame_range_with_principled_conversion(tmp_path, saved_blend):
    result = run(saved_blend, "--materials", "Paint", "--convert-principled", "--frames", "1-3", "--check",
                 "--format", "exr", "-o", tmp_path / "frames/f_##", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["materials"] == ["Paint"] and [f["frame"] for f in summary["frames"]] == [1, 2, 3]
    assert all(f["max_error"] <= BOUNDS["CYCLES"] for f in summary["frames"])
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == ["f_01.exr", "f_02.exr", "f_03.exr"]
    assert "3/3" in result.stderr  # the progress bar
    image = read(tmp_path / "frames" / "f_01.exr")
    # the converted diffuse is the base colour: blue dominates the lit sphere
    centre = image[20:28, 20:28, :3].mean(axis=(0, 1))
    assert centre[2] > centre[0] * 1.5


def test_preset_by_name(tmp_path, saved_blend):
    result = run(saved_blend, "--preset", "gold", "-o", tmp_path / "gold", "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert sorted(json.loads(result.stdout)["materials"]) == ["Other", "Paint"]
    assert (tmp_path / "gold.png").is_file()

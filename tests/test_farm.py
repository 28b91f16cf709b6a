"""Render farms: the batch command as Flamenco runs it (its frame lists,
the lines its worker reads, a task killed with SIGKILL, the extension
installed once per worker), and, in the slow tier, the project's job type
on a real Flamenco manager with two real workers on 127.0.0.1: a job
rendered in chunks, a worker killed in the middle of a task, a job
cancelled."""

import contextlib
import json
import os
import re
import signal
import socket
import subprocess
from pathlib import Path

import bpy  # noqa: F401 - the extension installed first (conftest)
import pytest

from conftest import ROOT
from devtools import farm as flamenco_farm
from devtools import flamenco
from devtools.runs import RENDER, read, run

WORKER_SOURCE = flamenco.source_dir() / "internal" / "worker" / "command_blender.go"


def _batch():
    from bl_ext.user_default.fixed_function.addon import batch
    return batch


def _flamenco_regexes() -> dict[str, re.Pattern]:
    """The regular expressions Flamenco's worker reads a render's output
    with, from its own source (Go's syntax is Python's for these)."""
    if not WORKER_SOURCE.is_file():
        pytest.skip(f"Flamenco's source is not at {WORKER_SOURCE}")
    found = dict(re.findall(r"(regexp\w+)\s*=\s*regexp\.MustCompile\(`([^`]*)`\)", WORKER_SOURCE.read_text()))
    assert set(found) >= {"regexpFileSaved", "regexpFrameRendered", "regexpFrameSkipped"}, found
    return {name: re.compile(pattern) for name, pattern in found.items()}


_animated_blend = flamenco_farm.animated_startup_blend


@pytest.fixture
def shot(tmp_path, ff):
    """The startup scene animated (EEVEE, its engine, compiles for seconds
    through llvmpipe: the runs below ask for Cycles)."""
    return _animated_blend(tmp_path / "shot.blend")


# --------------------------------------------------------------------------
# Frame lists as farms write them


@pytest.mark.parametrize("text, frames", [
    ("1-24", list(range(1, 25))), ("7", [7]), ("1,2", [1, 2]), ("1-3,5", [1, 2, 3, 5]),
    ("3, 5-7, 10", [3, 5, 6, 7, 10]), ("1..3,10", [1, 2, 3, 10]), ("-2-0", [-2, -1, 0]), ("-5--3", [-5, -4, -3]),
    ("5,1-2,2", [1, 2, 5]),  # in order, each once, as Flamenco reads a frame list
])
def test_frames_as_render_farms_write_them(ff, text, frames):
    assert _batch().parse_frames(text) == frames


@pytest.mark.parametrize("text", ["", "3-1", "1,,2", "a", "1-", "1-2-3", "1048575", "1-2000000", "1;2"])
def test_frames_that_are_not_frames(ff, text):
    import argparse
    with pytest.raises(argparse.ArgumentTypeError):
        _batch().parse_frames(text)


def test_a_farm_chunk_renders_its_frames(tmp_path, shot):
    """Flamenco's chunks ("1,2", "1-3,5") render those frames, in order."""
    result = run(shot, "--frames", "1-2,4", "--engine", "CYCLES", "--resolution", "32x24", "-o", "out/f_##",
                 "--json", "-", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert [f["frame"] for f in json.loads(result.stdout)["frames"]] == [1, 2, 4]
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["f_01.png", "f_02.png", "f_04.png"]


# --------------------------------------------------------------------------
# What Flamenco's worker reads


def test_timecode_as_blender_prints_it(ff):
    from bl_ext.user_default.fixed_function.addon.batch_process import timecode
    assert [timecode(s) for s in (0.0, 0.27, 61.5, 3723.456)] == ["00:00.00", "00:00.27", "01:01.50",
                                                                  "01:02:03.46"]


def test_saved_and_time_lines_as_flamenco_reads_them(tmp_path, shot):
    """Each frame written prints ``Saved: '<path>'`` (the final file's
    absolute path, there when the line comes) and ``Time: ...``, each
    frame kept by --skip-existing a skip line: matched by the regular
    expressions of Flamenco's own worker source, one per frame."""
    regexes = _flamenco_regexes()
    result = run(shot, "--frames", "1,3", "--engine", "CYCLES", "--resolution", "32x24", "-o", "out/f_##",
                 cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    lines = result.stderr.splitlines()
    saved = [m[1] for m in map(regexes["regexpFileSaved"].search, lines) if m]
    assert saved == [str(tmp_path / "out" / "f_01.png"), str(tmp_path / "out" / "f_03.png")], result.stderr
    times = [m[1] for m in map(regexes["regexpFrameRendered"].search, lines) if m]
    assert len(times) == 2 and all(re.fullmatch(r"\d\d:\d\d\.\d\d", t) for t in times), times
    again = run(shot, "--frames", "1-3", "--skip-existing", "--engine", "CYCLES", "--resolution", "32x24",
                "-o", "out/f_##", cwd=tmp_path)
    assert again.returncode == 0, again.stderr
    lines = again.stderr.splitlines()
    assert sum(bool(regexes["regexpFrameSkipped"].search(line)) for line in lines) == 2
    assert [m[1] for m in map(regexes["regexpFileSaved"].search, lines) if m] == [str(tmp_path / "out" / "f_02.png")]
    assert sum(bool(regexes["regexpFrameRendered"].search(line)) for line in lines) == 1
    assert not [line for line in result.stdout.splitlines() if line]  # standard output carries none of it


# --------------------------------------------------------------------------
# Killed with SIGKILL, as Flamenco stops a task


def _dead_pid() -> int:
    process = subprocess.Popen(["true"])
    process.wait()
    return process.pid


def test_a_job_killed_with_sigkill_leaves_nothing(tmp_path, shot):
    """SIGKILL (Flamenco's way to stop a task) in the middle of a job with
    --check: the frames written are whole and of the right size, and
    nothing else is left, neither beside them (a part file) nor in the
    temporary folder (--check's folder, Blender's session folder)."""
    temporary, out = tmp_path / "tmp", tmp_path / "out"
    temporary.mkdir()
    proc = subprocess.Popen([*RENDER, str(shot), "--frames", "1-24", "--check", "--engine", "CYCLES",
                             "--resolution", "160x120",
                             "-o", str(out / "f_####")], cwd=tmp_path, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env={**os.environ, "TMPDIR": str(temporary)})
    try:
        flamenco_farm.wait_for("two frames", lambda: len(list(out.glob("f_*.png"))) >= 2, timeout=180, interval=0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        proc.kill()
        proc.wait()
    flamenco_farm.wait_for("the cleaner", lambda: not list(temporary.iterdir()) and
                           not list(out.glob(".*")), timeout=10)
    frames = sorted(out.iterdir())
    assert 2 <= len(frames) < 24 and all(p.name.startswith("f_") for p in frames)
    assert all(read(p).shape == (120, 160, 4) for p in frames)


def test_part_files_killed_jobs_left_go_at_the_next_start(tmp_path, shot):
    """A machine that went down leaves part files (its cleaner went down
    too): the next job of that machine in that folder removes those of
    processes no longer running, and only those."""
    batch_process = pytest.importorskip("bl_ext.user_default.fixed_function.addon.batch_process")
    out = tmp_path / "out"
    out.mkdir()
    host = socket.gethostname()
    stale = out / f"{batch_process.PART_PREFIX}{host}-{_dead_pid()}~f_0001.png"
    running = out / f"{batch_process.PART_PREFIX}{host}-{os.getpid()}~f_0002.png"
    elsewhere = out / f"{batch_process.PART_PREFIX}another-machine-{_dead_pid()}~f_0003.png"
    for path in (stale, running, elsewhere):
        path.write_bytes(b"half a frame")
    result = run(shot, "--frames", "4", "--engine", "CYCLES", "--resolution", "16x16", "-o", out / "f", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    # (a farm's chunk of one frame is numbered as the others are, even where the output has no '#')
    assert sorted(p.name for p in out.iterdir()) == sorted([running.name, elsewhere.name, "f_0004.png"])


def test_a_file_is_written_beside_its_place_then_moved(ff, tmp_path):
    """The part file is in the frame's own folder (one file system: the
    move is atomic) and named by machine and process."""
    from bl_ext.user_default.fixed_function.addon import batch_process
    part = batch_process.part_path(tmp_path / "f_0001.png")
    assert part.parent == tmp_path and part.name == \
        f"{batch_process.PART_PREFIX}{socket.gethostname()}-{os.getpid()}~f_0001.png"


# --------------------------------------------------------------------------
# The extension installed once per machine


@pytest.mark.slow
def test_the_extension_is_installed_once_per_version(tmp_path):
    """The first run installs the extension into the cached user folder of
    its version; later runs use it (the installed files untouched); a run
    killed while installing leaves no mark of a finished install, so the
    next one installs afresh."""
    env = {"FF_RENDER_CACHE": str(tmp_path / "cache")}
    assert run("--list", cwd=tmp_path, env=env).returncode == 0
    (folder,) = [p for p in (tmp_path / "cache").iterdir() if p.is_dir()]
    installed = folder / "user" / "extensions" / "user_default" / "fixed_function" / "__init__.py"
    first = installed.stat()
    again = run("lambert", "--resolution", "16x16", "-o", "out/l.png", cwd=tmp_path, env=env)
    assert again.returncode == 0, again.stderr
    assert installed.stat().st_ino == first.st_ino and installed.stat().st_mtime_ns == first.st_mtime_ns
    (folder / ".installed").unlink()  # as a run killed while installing leaves it
    assert run("--list", cwd=tmp_path, env=env).returncode == 0
    assert installed.stat().st_ino != first.st_ino and (folder / ".installed").is_file()


# --------------------------------------------------------------------------
# A real Flamenco: one manager, two workers


FRAME_SIZE = (64, 48)


@pytest.fixture(scope="module")
def farm(tmp_path_factory):
    try:
        binaries = flamenco.build()
    except FileNotFoundError as error:
        if os.environ.get("FF_CI_CLONE"):  # .ci/run: the farm is part of what CI proves
            raise
        pytest.skip(str(error))
    root = tmp_path_factory.mktemp("farm")
    with flamenco_farm.Farm(root, binaries) as farm:
        farm.add_worker("w1")
        farm.add_worker("w2")
        yield farm


def _frames_in(folder: Path) -> dict[int, Path]:
    """Every frame file in ``folder`` by number; a number twice is an error."""
    found: dict[int, Path] = {}
    for path in folder.glob("f_*.png"):
        number = int(path.stem[2:])
        assert number not in found, (path, found[number])
        found[number] = path
    return found


def _leftovers(farm, out: Path) -> list[str]:
    """What killed or cancelled renders left: part files beside the frames,
    anything in the renders' temporary folder."""
    return [p.name for p in out.glob(".*")] + [p.name for p in farm.tmp.iterdir()]


def _left_after_a_while(farm, out: Path, timeout: float = 10.0) -> list[str]:
    """The leftovers once the cleaners had ``timeout`` seconds."""
    with contextlib.suppress(TimeoutError):
        flamenco_farm.wait_for("the cleaners", lambda: not _leftovers(farm, out), timeout=timeout)
    return _leftovers(farm, out)


def _no_render_running(farm) -> bool:
    return not any(worker.render_processes() for worker in farm.workers if worker.process.poll() is None)


def _settings(blend: Path, out: Path, frames: str, chunk: int, **extra) -> dict:
    return {"blendfile": str(blend), "frames": frames, "chunk_size": chunk,
            "render_output_path": str(out / "f_######"), "engine": "FIXED_FUNCTION",
            "resolution": "%dx%d" % FRAME_SIZE, **extra}


@pytest.mark.slow
def test_a_job_renders_every_frame_once_in_chunks(farm, tmp_path):
    """12 frames in chunks of 3 through the REST API, with --check: every
    frame once, a PNG of the asked size within the engine's bound, each
    chunk's JSON summary beside its frames; both workers rendered."""
    blend, out = _animated_blend(tmp_path / "shot.blend"), tmp_path / "frames"
    job_id = farm.submit("twelve frames", _settings(blend, out, "1-12", 3, check=True))
    farm.wait_job(job_id, ("completed",), timeout=300)
    frames = _frames_in(out)
    assert sorted(frames) == list(range(1, 13))
    assert all(read(path).shape == (FRAME_SIZE[1], FRAME_SIZE[0], 4) for path in frames.values())
    tasks = farm.tasks(job_id)
    assert sorted(task["name"] for task in tasks) == ["render-1-3", "render-10-12", "render-4-6", "render-7-9"]
    summaries = [json.loads((out / f"fixed_function-{t['name'][len('render-'):]}.json").read_text()) for t in tasks]
    checked = [f for s in summaries for f in s["frames"]]
    assert sorted(f["frame"] for f in checked) == list(range(1, 13))
    assert all(f["within_bound"] and f["max_error"] <= s["check"]["bound"] for s in summaries for f in s["frames"])
    assert all(f["compared_pixels"] > 100 for f in checked)
    assert len({task["worker"]["id"] for task in tasks}) == 2  # the farm shared the work
    assert not _leftovers(farm, out)


@pytest.mark.slow
def test_a_worker_killed_mid_task_its_task_requeued_and_finished_by_the_other(farm, tmp_path):
    """SIGKILL to a worker and its render in the middle of a task (a
    machine failing); the worker deleted, as an operator does (Flamenco's
    own timeout check first runs five minutes after the manager starts):
    the manager requeues the task, the other worker finishes it, keeping
    the frames the killed one had written whole; every frame once, and
    nothing left of the killed render."""
    blend, out = _animated_blend(tmp_path / "shot.blend"), tmp_path / "frames"
    job_id = farm.submit("killed worker", _settings(blend, out, "1-24", 12, check=True, resolution="200x150",
                                                           engine="CYCLES"))  # slower frames: a kill lands mid-task
    victim = farm.workers[0]
    victim_id = farm.worker_id(victim.name)

    def victim_mid_task():
        for task in farm.api("GET", f"api/v3/jobs/{job_id}/tasks")["tasks"]:
            if task["status"] == "active":
                task = farm.api("GET", f"api/v3/tasks/{task['id']}")
                if task.get("worker", {}).get("id") == victim_id:
                    first, last = map(int, task["name"][len("render-"):].split("-"))
                    done = [n for n in _frames_in(out) if first <= n <= last]
                    if 1 <= len(done) < last - first + 1:
                        return task
        return None

    task = flamenco_farm.wait_for("the victim mid-task", victim_mid_task, timeout=300, interval=0.05)
    renders = victim.kill()
    assert renders, "the victim had no render process"
    kept = {n for n in _frames_in(out)}
    assert farm.api("GET", f"api/v3/tasks/{task['id']}")["status"] == "active"  # the manager does not know yet
    farm.delete_worker(victim_id)
    farm.workers.remove(victim)
    requeued = farm.api("GET", f"api/v3/tasks/{task['id']}")
    assert requeued["status"] in ("queued", "active", "completed"), requeued
    farm.wait_job(job_id, ("completed",), timeout=300)
    finished = farm.api("GET", f"api/v3/tasks/{task['id']}")
    assert finished["worker"]["id"] == farm.worker_id(farm.workers[0].name) != victim_id
    frames = _frames_in(out)
    assert sorted(frames) == list(range(1, 25))
    assert all(read(path).shape == (150, 200, 4) for path in frames.values())
    chunk = task["name"][len("render-"):]
    summary = json.loads((out / f"fixed_function-{chunk}.json").read_text())
    skipped = {f["frame"] for f in summary["frames"] if f.get("skipped")}
    assert skipped and skipped <= kept  # the killed render's whole frames were kept, not rendered again
    assert all(f["within_bound"] for f in summary["frames"] if not f.get("skipped"))
    assert _left_after_a_while(farm, out) == []
    farm.add_worker("w3")  # two workers again for what follows


@pytest.mark.slow
def test_a_cancelled_job_stops_and_leaves_nothing(farm, tmp_path):
    """A job cancelled while its tasks render: the workers stop their
    renders (Flamenco kills them with SIGKILL), the job and its tasks are
    canceled, the frames written are whole, nothing else is left."""
    blend, out = _animated_blend(tmp_path / "shot.blend"), tmp_path / "frames"
    job_id = farm.submit("cancelled", _settings(blend, out, "1-400", 200, check=True, resolution="200x150",
                                                        engine="CYCLES"))
    flamenco_farm.wait_for("two frames", lambda: len(_frames_in(out)) >= 2, timeout=300, interval=0.05)
    farm.cancel(job_id)
    farm.wait_job(job_id, ("canceled",), timeout=120)
    flamenco_farm.wait_for("the renders stopped", lambda: _no_render_running(farm), timeout=60)
    assert _left_after_a_while(farm, out) == []
    assert {task["status"] for task in farm.tasks(job_id)} <= {"canceled", "completed"}
    frames = _frames_in(out)
    assert 2 <= len(frames) < 400
    assert all(read(path).shape == (150, 200, 4) for path in frames.values())
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith("f_")) == []  # no summary: killed


def test_the_job_type_is_flamencos_javascript_with_its_settings():
    """The job type a studio drops into the manager's scripts/ folder: the
    settings named as Flamenco's own Blender job type names them, the
    batch command's own, each shown in the add-on where it should be."""
    script = (ROOT / "farm" / "flamenco" / "fixed_function.js").read_text()
    settings = dict(re.findall(r'\{ key: "(\w+)"(.*?)(?=\{ key: |\]\s*\};)', script, re.S))
    assert {"blendfile", "frames", "chunk_size", "render_output_path", "engine", "resolution", "samples",
            "render_settings", "check", "format"} <= set(settings)
    assert 'argsBefore: ["-q", "-c", "fixed_function"]' in script and 'exeArgs: ""' in script
    engines = re.findall(r'"(\w+)"', re.search(r'choices: \[([^\]]*)\]', settings["engine"])[1])
    assert engines[0] == "FILE" and set(engines[1:]) == set(_batch_engines())
    for key in ("chunk_size", "engine", "resolution", "samples", "render_settings", "check", "format"):
        assert 'visible: "submission"' in settings[key], key  # shown in the add-on, when submitting
    assert 'visible: "web"' in settings["blendfile"] and "showLinkButton: true" in settings["frames"]


def _batch_engines() -> list[str]:
    """The batch command's --engine values, read from its source (this test needs no Blender)."""
    text = (ROOT / "addon" / "batch.py").read_text()
    return re.findall(r'"(\w+)":', re.search(r"ENGINES = \{([^}]*)\}", text)[1])

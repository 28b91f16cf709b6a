"""Every command the README shows is run by a test, as a process, the way
the README writes it: the commands are read from the README itself (its
shell blocks and the commands quoted in its text), each has an entry in
``COMMANDS`` naming the test that runs it, and the tests here run the
README's own text of each (only the output folder of a benchmark is a
temporary one, so the committed results stay)."""

from __future__ import annotations

import json
import re
import shlex
import shutil
import subprocess
import sys
import textwrap

import bpy
import numpy as np
import pytest

from conftest import ROOT
from devtools.runs import CLI_STUB, own_lines, read, run

README = (ROOT / "README.md").read_text()
SUITE = "the test suite itself (this run)"

#: README command -> the test that runs it ("file.py::test"), or why none
#: can beyond the suite itself.
COMMANDS = {
    "make demo": "test_readme.py::test_make_demo_renders_the_course_figures",
    "make test": SUITE,
    "make test-slow": SUITE,
    "make test BLENDER=5.2": SUITE + " on Blender 5.2.3 (.ci/run)",
    "make test-5.2": SUITE + " on Blender 5.2.3 (.ci/run)",
    ".ci/run": SUITE + ", from a clean clone on both Blenders",
    "pytest tests/test_stress.py -s": SUITE,
    "make zip": "test_readme.py::test_make_zip_builds_the_extension",
    "make bench": "test_readme.py::test_the_benchmark_runs",
    "python bench/run.py": "test_readme.py::test_the_benchmark_runs",
    "python bench/run.py --only-colour": "test_readme.py::test_the_colour_benchmark_runs",
    "python bench/run.py --only-edits": "test_readme.py::test_the_edit_benchmark_runs",
    "python bench/nodes.py": "test_readme.py::test_the_node_count_runs",
    "python bench/shade_models.py --repeats 3": "test_readme.py::test_the_shade_model_benchmark_runs",
    "python examples/fly_through.py": "test_examples.py::test_fly_through_example_renders_its_frames",
    "python devtools/corpus.py DIR...": "test_readme.py::test_the_corpus_command_on_the_startup_file",
    ".venv/bin/python render.py job.blend --frames 1-120 -o out/shot/frame_####":
        "test_readme.py::test_render_py_as_the_readme_runs_it",
    ".venv/bin/python render.py job.blend --materials Paint,Floor --convert-principled --check --json summary.json":
        "test_readme.py::test_render_py_as_the_readme_runs_it",
    ".venv/bin/python render.py phong_grid --preset gold --resolution 640x384 --engine EEVEE":
        "test_readme.py::test_render_py_in_eevee_as_the_readme_runs_it",
    ".venv/bin/python render.py --list": "test_readme.py::test_render_py_as_the_readme_runs_it",
    "blender -q -c fixed_function job.blend --frames 1-120 -o //frames/f_#### --json -":
        "test_readme.py::test_the_shipped_command_as_the_readme_runs_it",
    "blender -c fixed_function": "test_readme.py::test_the_shipped_command_as_the_readme_runs_it",
    "blender -c extension install-file -r user_default -e fixed_function-0.1.0.zip":
        "test_readme.py::test_the_shipped_command_as_the_readme_runs_it",  # the same install, through the bpy module
    "blender -b file.blend -a": "test_real_scenes.py::test_animation_renders_every_frame_with_no_sync",
}

PREFIXES = ("make ", ".ci/", "python ", ".venv/bin/python ", "pytest ", "blender ")


def readme_commands() -> list[str]:
    """The commands the README shows: each line of its shell blocks, and
    each command quoted in its text (`make bench`, `python bench/run.py`)."""
    found = []
    for body in re.findall(r"```sh\n(.*?)```", README, re.S):
        found += [line.split("  #")[0].strip() for line in body.splitlines() if line.strip()]
    for quoted in re.findall(r"`([^`]+)`", re.sub(r"```.*?```", "", README, flags=re.S)):
        text = " ".join(quoted.split())
        if text.startswith(PREFIXES) or text == ".ci/run":
            found.append(text)
    return list(dict.fromkeys(found))


def readme_line(start: str) -> list[str]:
    """The README's own command starting with ``start``, as arguments."""
    (line,) = [c for c in readme_commands() if c.startswith(start)]
    return shlex.split(line)


def test_every_command_the_readme_shows_has_a_test():
    commands = readme_commands()
    assert len(commands) >= 20, commands
    missing = [c for c in commands if c not in COMMANDS]
    assert not missing, f"README commands no test runs: {missing}"
    for command, where in COMMANDS.items():
        if where.startswith(SUITE):
            continue
        module, _, name = where.partition("::")
        source = (ROOT / "tests" / module).read_text()
        assert f"def {name}(" in source, f"{command!r}: no {where}"


# --------------------------------------------------------------------------
# render.py and the shipped command


@pytest.fixture
def job_blend(tmp_path):
    """The README's job.blend: Blender's startup scene, its Cube's material
    renamed "Paint", a floor in "Floor" (both Principled BSDFs), small."""
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    bpy.data.materials["Material"].name = "Paint"
    bpy.ops.mesh.primitive_plane_add(size=8.0, location=(0.0, 0.0, -1.0))
    floor = bpy.data.materials.new("Floor")
    floor.node_tree.nodes["Principled BSDF"].inputs["Base Color"].default_value = (0.2, 0.5, 0.2, 1.0)
    bpy.context.object.data.materials.append(floor)
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y = 24, 18
    path = tmp_path / "job.blend"
    bpy.ops.wm.save_as_mainfile(filepath=str(path))
    return path


def _render_py(args: list[str], cwd, timeout=600):
    """render.py with the README's arguments (``.venv/bin/python render.py``
    is this interpreter and the checkout's render.py)."""
    assert args[:2] == [".venv/bin/python", "render.py"], args
    return run(*args[2:], cwd=cwd, timeout=timeout)


def test_render_py_as_the_readme_runs_it(tmp_path, job_blend):
    frames = _render_py(readme_line(".venv/bin/python render.py job.blend --frames"), tmp_path)
    assert frames.returncode == 0, frames.stderr
    assert len(list((tmp_path / "out" / "shot").glob("frame_*.png"))) == 120
    checked = _render_py(readme_line(".venv/bin/python render.py job.blend --materials"), tmp_path)
    assert checked.returncode == 0, checked.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["materials"] == ["Paint", "Floor"] and summary["frames"][0]["max_error"] <= 1e-4
    listed = _render_py(readme_line(".venv/bin/python render.py --list"), tmp_path)
    assert listed.returncode == 0 and listed.stdout.startswith("examples: example, "), listed.stderr
    assert "presets: emerald," in listed.stdout


@pytest.mark.slow
def test_render_py_in_eevee_as_the_readme_runs_it(tmp_path):
    result = _render_py(readme_line(".venv/bin/python render.py phong_grid"), tmp_path)
    assert result.returncode == 0, result.stderr
    image = read(tmp_path / "out" / "render" / "frame_0001.png")
    assert image.shape == (384, 640, 4) and image[..., :3].max() > 0.5


def test_the_shipped_command_as_the_readme_runs_it(tmp_path, job_blend):
    """``blender -q -c fixed_function ARGS`` through the bpy module (no
    blender binary here): the zip installed as ``blender -c extension
    install-file`` does, then the command the extension registered, with
    the README's ARGS (``-q`` is Blender's own)."""
    from devtools import harness
    args = readme_line("blender -q -c fixed_function")
    assert args[:4] == ["blender", "-q", "-c", "fixed_function"], args
    package = harness.build_zip(tmp_path / "dist")
    stub = tmp_path / "blender_c.py"
    stub.write_text(textwrap.dedent(CLI_STUB))
    blender = [sys.executable, "-I", str(stub), str(tmp_path / "user"), str(package)]
    result = run(*args[4:], cwd=tmp_path, command=blender, timeout=600)
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)  # --json -: standard output is the summary alone
    assert len(summary["frames"]) == 120 and len(list((tmp_path / "frames").glob("f_*.png"))) == 120
    assert not own_lines(result.stderr, "fixed_function: error")


# --------------------------------------------------------------------------
# make targets and the examples


def test_make_zip_builds_the_extension(tmp_path):
    makefile = (ROOT / "Makefile").read_text()
    (command,) = re.findall(r"^zip: setup\n\t\$\(BIN\)/python -c '(.*)'$", makefile, re.M)
    result = subprocess.run([sys.executable, "-c", command], cwd=tmp_path, capture_output=True, text=True,
                            timeout=300, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert result.returncode == 0, result.stderr
    assert (tmp_path / result.stdout.strip()).is_file() and result.stdout.strip().startswith("dist/fixed_function-")


@pytest.mark.slow
def test_make_demo_renders_the_course_figures(tmp_path):
    """``make demo``: the main job at its own size (128 px panels)."""
    makefile = (ROOT / "Makefile").read_text()
    assert "\t$(BIN)/python examples/main_job.py --out out\n" in makefile
    result = subprocess.run([sys.executable, str(ROOT / "examples" / "main_job.py"), "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=1200)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    assert result.stdout.splitlines()[-1] == "main job: OK"


def _bench(args: list[str], tmp_path, timeout=3000):
    """A benchmark command as the README writes it, writing to ``tmp_path``
    (with the committed results there, for the commands that update them)."""
    assert args[0] == "python" and args[1].startswith("bench/"), args
    shutil.copy(ROOT / "bench" / "results.json", tmp_path / "results.json")
    return subprocess.run([sys.executable, str(ROOT / args[1]), *args[2:], "--out", str(tmp_path)]
                          if args[1] != "bench/nodes.py" else [sys.executable, str(ROOT / args[1]), *args[2:]],
                          capture_output=True, text=True, timeout=timeout, cwd=tmp_path)


def test_the_node_count_runs(tmp_path):
    nodes = _bench(readme_line("python bench/nodes.py"), tmp_path)
    assert nodes.returncode == 0 and "| **per pixel** |" in nodes.stdout, nodes.stderr[-2000:]


@pytest.mark.slow
def test_the_colour_benchmark_runs(tmp_path):
    colour = _bench(readme_line("python bench/run.py --only-colour"), tmp_path)
    assert colour.returncode == 0, colour.stderr[-2000:]
    assert len(json.loads((tmp_path / "results.json").read_text())["object_colour"]) == 2


def test_the_edit_benchmark_runs(tmp_path):
    result = _bench(readme_line("python bench/run.py --only-edits"), tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    edits = {r["shade_model"]: r for r in json.loads((tmp_path / "results.json").read_text())["edits"]}
    assert edits["SMOOTH"]["modifier_groups"] == 1 and edits["PIXEL"]["modifier_groups"] == 0
    assert "SMOOTH edit: " in (tmp_path / "results.md").read_text()


@pytest.mark.slow
def test_the_benchmark_runs(tmp_path):
    """``make bench`` (``python bench/run.py``): minutes."""
    result = _bench(readme_line("python bench/run.py")[:2], tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["timings"]["sync"]["rebuilt"] == 100 and results["edits"]
    assert (tmp_path / "results.md").is_file() and (tmp_path / "plot.png").is_file()


@pytest.mark.slow
def test_the_shade_model_benchmark_runs(tmp_path):
    result = _bench(readme_line("python bench/shade_models.py"), tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    assert (tmp_path / "shade_models.json").is_file()


def test_the_corpus_command_on_the_startup_file(tmp_path):
    """``python devtools/corpus.py``: on Blender's startup file alone here
    (the corpus itself is fetched, never committed)."""
    out = tmp_path / "corpus.json"
    result = subprocess.run([sys.executable, str(ROOT / "devtools" / "corpus.py"), "--startup", "--engine", "CYCLES",
                             "--resolution", "32x24", "--json", str(out)], capture_output=True, text=True,
                            timeout=600, cwd=tmp_path)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    (entry,) = json.loads(out.read_text())
    assert entry["outcome"] == "checked" and entry["summary"]["frames"][0]["max_error"] <= 1e-4
    assert "1 files: 1 rendered, 1 checked, 0 failed" in result.stdout
    assert np.isfinite(entry["summary"]["frames"][0]["max_error"])

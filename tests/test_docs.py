"""The README and the manual, checked like code.

Every fenced code block runs the way the page writes it: shell blocks as
processes in a scratch folder that mirrors the checkout, Python blocks
through the bpy module (in this process on Blender's startup file, or in a
fresh process).  A marker on the line before a block changes that,
``<!-- doc-test: KIND [ARGUMENT] -->``: ``startup`` (the default for
Python), ``process``, ``pytest``, ``blender`` (``blender -c fixed_function``
run through the bpy module as the zip installs it: no Blender binary
here), ``suite`` (runs this suite or CI),
``covered-by TEST``, ``slow``, ``benchmark`` (a command of hours, run by
hand: each script it runs must parse its options, ``--help``), ``xfail
REASON``.  Besides: every relative
link and anchor resolves, every quoted file exists, the generated numbers
are what ``docs/publish.py`` writes, ``docs/figures.py`` makes every
picture the pages show, and the pages name every setting, option, exit
status, JSON field and message the code has.
"""

from __future__ import annotations

import ast
import importlib.metadata
import json
import os
import re
import shutil
import subprocess
import sys
import textwrap
import tomllib
from dataclasses import dataclass
from pathlib import Path
from types import SimpleNamespace

import pytest

from devtools.runs import CLI_STUB
from conftest import ROOT, installed

sys.path.insert(0, str(ROOT / "docs"))
import publish

PAGES = publish.PAGES
MANUAL = ROOT / "docs" / "manual"
#: Files a page may link before they exist, and why (none now).
PENDING: dict[str, str] = {}
RUNNABLE = {"sh": "shell", "bash": "shell", "shell": "shell", "python": "python", "py": "python"}
INERT = {"text", "json", "toml"}
KINDS = {"startup", "process", "pytest", "blender", "suite", "covered-by", "slow", "benchmark", "xfail"}


def _rel(path: Path) -> str:
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


# --------------------------------------------------------------------------
# Reading pages


FENCE = re.compile(r"^```(?P<lang>[\w-]*)\n(?P<code>.*?)^```[ \t]*$", re.M | re.S)
MARK = re.compile(r"<!-- doc-test: (?P<kind>[\w-]+)(?: (?P<arg>.*?))? -->[ \t]*$")


@dataclass(frozen=True)
class Block:
    page: Path
    line: int
    lang: str
    code: str
    kind: str = ""
    arg: str = ""

    @property
    def id(self) -> str:
        return f"{_rel(self.page)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    text = page.read_text()
    found = []
    for match in FENCE.finditer(text):
        line = text.count("\n", 0, match.start()) + 1
        before = text[:match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        mark = MARK.search(before)
        found.append(Block(page, line, match.group("lang"), match.group("code"),
                           mark.group("kind") if mark else "", (mark.group("arg") or "") if mark else ""))
    return found


ALL_BLOCKS = [b for page in PAGES for b in blocks(page)]


def prose(text: str) -> str:
    """``text`` without its fenced blocks (links and spans in code do not count)."""
    return FENCE.sub("", text)


def slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation but '-' and
    '_' dropped, spaces as '-'."""
    text = re.sub(r"[`*]", "", heading.strip().lower())
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    found = set()
    for line in prose(page.read_text()).splitlines():
        match = re.match(r"^#{1,6} (.+)$", line)
        if match:
            base = slug(match.group(1))
            count = seen.get(base, 0)
            found.add(base if count == 0 else f"{base}-{count}")
            seen[base] = count + 1
    return found


LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\((?P<target>[^)\s]+)(?: \"[^\"]*\")?\)")


def links(page: Path) -> list[str]:
    text = re.sub(r"`[^`\n]*`", "", prose(page.read_text()))
    return [m.group("target") for m in LINK.finditer(text)]


def resolve(page: Path, target: str) -> str | None:
    """Why ``target`` (relative to ``page``) does not resolve, or None."""
    path, _, anchor = target.partition("#")
    file = (page.parent / path).resolve() if path else page
    if file.is_relative_to(ROOT) and _rel(file) in PENDING:
        return None
    if not file.exists():
        return f"no file {path}"
    if anchor:
        if file.suffix != ".md":
            return f"an anchor into {path}, not a page"
        if anchor not in anchors(file):
            return f"no section #{anchor} in {_rel(file)}"
    return None


def table(page: Path | str, header: str) -> list[list[str]]:
    """The rows (cells, stripped) of every table in ``page`` (a page, or
    its text) whose header row starts with ``header``."""
    rows, inside = [], False
    for line in prose(page if isinstance(page, str) else page.read_text()).splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]]
            if not inside:
                inside = cells[0] == header
                continue
            if set("".join(cells)) <= set("-: "):
                continue
            rows.append(cells)
        else:
            inside = False
    return rows


def code_spans(text: str) -> list[str]:
    return re.findall(r"`([^`\n]+)`", text)


def normalised(text: str) -> str:
    return re.sub(r"\s+", " ", text.replace("`", "")).strip()


# --------------------------------------------------------------------------
# Links, files and generated numbers (no Blender)


def test_every_page_is_reachable_from_the_readme_or_the_manual_index():
    linked = set()
    for page in [p for p in (ROOT / "README.md", MANUAL / "index.md") if p in PAGES]:
        for target in links(page):
            path = target.partition("#")[0]
            if path and not re.match(r"\w+://", path):
                linked.add((page.parent / path).resolve())
    missing = [_rel(p) for p in PAGES if p.suffix == ".md" and p.resolve() not in linked
               and p not in (ROOT / "README.md", MANUAL / "index.md")]
    assert not missing, f"pages nothing links: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_relative_links_and_anchors_resolve(page):
    broken = []
    for target in links(page):
        if re.match(r"[a-z]+:", target):
            continue
        why = resolve(page, target)
        if why:
            broken.append(f"{target}: {why}")
    assert not broken, broken


def test_the_link_check_can_fail(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("# A Title: here\n\n[a](#a-title-here) [b](page.md#nowhere) [c](missing.md) `[d](gone.md)`\n")
    assert [resolve(page, t) is None for t in links(page)] == [True, False, False]


QUOTED = re.compile(r"^(?:bench|docs|examples|tests|addon|core|nodes|devtools|oracle|\.ci)/[\w./-]*$")


@pytest.mark.parametrize("page", PAGES, ids=_rel)
def test_quoted_files_exist(page):
    """A file a page names in code (`bench/results/results.md`) exists."""
    missing = [span for span in code_spans(prose(page.read_text()))
               if QUOTED.match(span) and span not in PENDING and not (ROOT / span).exists()]
    assert not missing, missing


def test_quoted_pins_are_the_requirements():
    pins = {line.strip() for file in ROOT.glob("requirements*.txt") for line in file.read_text().splitlines()}
    quoted = {span for page in PAGES for span in code_spans(page.read_text()) if re.fullmatch(r"[\w.-]+==[\w.]+", span)}
    assert quoted and quoted <= pins, quoted - pins


def test_generated_numbers_are_what_publish_writes():
    assert not publish.differences(), "\n".join(publish.differences())
    used = {s for page in PAGES for s in publish.sources(page.read_text())}
    assert set(publish.SECTIONS) <= used, f"sections no page shows: {set(publish.SECTIONS) - used}"


def test_a_hand_edited_number_is_caught():
    page = next(p for p in PAGES if "bench/results/results.md#backend" in p.read_text())
    text = page.read_text()
    start = text.index("<!-- generated: bench/results/results.md#backend -->")
    edited = text[:start] + re.sub(r"\d\.\d{3}", "9.999", text[start:], count=1)
    assert edited != text and publish.publish(edited) == text
    assert publish.differences([page]) == []
    with pytest.raises(publish.PublishError):
        publish.generate("bench/results/results.md#no such table")
    with pytest.raises(publish.PublishError):
        publish.generate("bench/nothing.md#table")


def test_figures_script_makes_every_picture_the_pages_show(tmp_path):
    shown = {(page.parent / target.partition("#")[0]).resolve() for page in PAGES for target in links(page)
             if target.endswith(".png") and "/img/" in f"/{target}"}
    committed = {p.resolve() for p in (MANUAL / "img").glob("*.png")}
    assert shown == committed, (sorted(map(str, shown - committed)), sorted(map(str, committed - shown)))
    result = subprocess.run([sys.executable, str(ROOT / "docs" / "figures.py"), "--size", "24", "--out", str(tmp_path)],
                            capture_output=True, text=True, timeout=600, env=_env(tmp_path))
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-3000:]
    made = {p.name for p in tmp_path.glob("*.png") if p.stat().st_size > 200}
    assert made == {p.name for p in committed}, (made, {p.name for p in committed})


# --------------------------------------------------------------------------
# The code blocks


def _env(tmp_path: Path) -> dict:
    env = dict(os.environ)
    env["BLENDER_USER_RESOURCES"] = str(tmp_path / "blender-user")
    env.pop("PYTEST_CURRENT_TEST", None)
    return env


def _environment_matches(requirements: Path) -> bool:
    """Whether this process's packages are exactly the pinned ones."""
    for line in requirements.read_text().splitlines():
        name, _, version = line.strip().partition("==")
        if not name:
            continue
        try:
            if importlib.metadata.version(name) != version:
                return False
        except importlib.metadata.PackageNotFoundError:
            return False
    return True


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A folder that looks like the checkout (its entries linked, the
    benchmark's results copied so a block cannot rewrite them), with the
    files the pages' commands use: job.blend (Blender's startup scene, its
    material named Paint, a Floor with a material of its own, Cycles at
    32 x 18, frames 1 to 24) and the extension's zip in dist/.  ``make`` reinstalls an
    environment older than its requirements: where this one is exactly the
    pinned versions, the copied requirements are dated before it."""
    folder = tmp_path_factory.mktemp("checkout")
    for entry in ROOT.iterdir():
        if entry.name in (".git", "out", "dist", "bench") or entry.name.startswith("requirements"):
            continue
        (folder / entry.name).symlink_to(entry)
    shutil.copytree(ROOT / "bench", folder / "bench")
    stamp = ROOT / ".venv" / ".installed"
    for requirements in ROOT.glob("requirements*.txt"):
        shutil.copy(requirements, folder / requirements.name)
        if requirements.name == "requirements.txt" and stamp.exists() and _environment_matches(requirements) \
                and Path(sys.prefix).resolve() == (ROOT / ".venv").resolve():
            os.utime(folder / requirements.name, (stamp.stat().st_mtime - 60,) * 2)
    _job_blend(folder / "job.blend")
    from devtools import harness
    harness.build_zip(folder / "dist")
    return folder


def _job_blend(path: Path) -> None:
    installed()
    import bpy
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    bpy.data.materials["Material"].name = "Paint"
    bpy.ops.mesh.primitive_plane_add(size=8.0, location=(0.0, 0.0, -1.0))
    floor = bpy.context.active_object
    floor.name = "Floor"
    floor.data.materials.append(bpy.data.materials.new("Floor"))
    scene.render.engine = "CYCLES"
    scene.render.resolution_x, scene.render.resolution_y, scene.render.resolution_percentage = 32, 18, 100
    scene.frame_start, scene.frame_end = 1, 24
    cube = bpy.data.objects["Cube"]
    for frame, angle in ((1, 0.0), (24, 1.5)):
        cube.rotation_euler[2] = angle
        cube.keyframe_insert("rotation_euler", frame=frame)
    bpy.ops.wm.save_as_mainfile(filepath=str(path), copy=True)
    bpy.ops.wm.read_homefile(use_empty=True)


def _block_params():
    params = []
    for block in ALL_BLOCKS:
        if block.lang in INERT or block.lang not in RUNNABLE:
            continue
        marks = [pytest.mark.slow] if block.kind == "slow" else []
        params.append(pytest.param(block, id=block.id, marks=marks))
    return params


def test_every_block_is_of_a_known_language_and_kind():
    for block in ALL_BLOCKS:
        assert block.lang in RUNNABLE or block.lang in INERT, f"{block.id}: ```{block.lang}"
        assert not block.kind or block.kind in KINDS, f"{block.id}: doc-test: {block.kind}"
        if block.lang == "json":
            json.loads(block.code)
        if block.kind in ("covered-by", "xfail"):
            assert block.arg, f"{block.id}: {block.kind} needs an argument"


def _covering_test_exists(name: str) -> bool:
    path, _, function = name.partition("::")
    file = ROOT / path
    return file.is_file() and any(isinstance(n, ast.FunctionDef) and n.name == function
                                  for n in ast.parse(file.read_text()).body)


SUITE_COMMANDS = re.compile(r"^(make test(-slow|-4\.5|-5\.2)?|\.ci/run|\.venv/bin/python -m pytest\b.*)$")


def _commands(code: str) -> list[str]:
    return [line.split("#")[0].strip() for line in code.splitlines() if line.split("#")[0].strip()]


def _benchmark_scripts(code: str) -> list[str]:
    """The Python scripts a benchmark block runs: directly, or through the
    recipe of its make target."""
    scripts = []
    for command in _commands(code):
        words = command.split()
        if words[0] == "make":
            recipe = re.search(rf"^{re.escape(words[1])}:.*\n((?:\t.*\n)+)", (ROOT / "Makefile").read_text(), re.M)
            assert recipe, f"no make target {words[1]}"
            scripts += [w for line in recipe.group(1).splitlines() for w in line.split() if w.endswith(".py")]
        else:
            scripts += [w for w in words if w.endswith(".py")]
    assert scripts, code
    return scripts


@pytest.mark.parametrize("block", _block_params())
def test_code_block_runs(block, scratch, tmp_path, request):
    if block.kind == "blender":
        _run_blender(block, scratch, tmp_path)
        return
    if block.kind == "suite":
        for command in _commands(block.code):
            assert SUITE_COMMANDS.match(command), command
            target = command.split()[1] if command.startswith("make ") else None
            assert target is None or re.search(rf"^{re.escape(target)}\b|[ \t]{re.escape(target)}\b",
                                               (ROOT / "Makefile").read_text(), re.M), target
        assert (ROOT / ".ci" / "run").stat().st_mode & 0o111
        pytest.skip("runs the test suite itself")
    if block.kind == "benchmark":
        for script in _benchmark_scripts(block.code):
            result = subprocess.run([sys.executable, script, "--help"], cwd=ROOT, capture_output=True, text=True,
                                    timeout=120)
            assert result.returncode == 0 and "usage" in result.stdout, (script, result.stderr[-2000:])
        pytest.skip("a benchmark is a command run by hand, never a test: its scripts parse their options")
    if block.kind == "covered-by":  # a long command another test runs (beside it, the suite's own commands)
        assert _covering_test_exists(block.arg), f"no test {block.arg}"
        assert sum(not SUITE_COMMANDS.match(c) for c in _commands(block.code)) == 1, block.code
        pytest.skip(f"covered by {block.arg}")
    try:
        _run(block, scratch, tmp_path, request)
    except AssertionError:
        if block.kind == "xfail":
            pytest.xfail(block.arg)
        raise
    if block.kind == "xfail":
        pytest.fail(f"{block.id} passes now: remove its xfail marker ({block.arg})")


_SHIPPED_RUNS: dict[str, subprocess.CompletedProcess] = {}


def _run_blender(block: Block, scratch: Path, tmp_path: Path) -> None:
    """A block of ``blender`` commands, with no Blender binary: ``blender -c
    extension install-file ... ZIP`` names the zip the checkout builds, and
    ``blender [-q] -c fixed_function ARGS`` runs the command the extension
    registers, installed from that zip into a fresh user folder, with the
    page's ARGS in the scratch checkout (the same command is run once)."""
    import shlex
    (package,) = (scratch / "dist").glob("fixed_function-*.zip")
    commands = _commands(block.code)
    assert commands and all(c.startswith("blender ") for c in commands), block.code
    for command in commands:
        args = shlex.split(command)[1:]
        if args[:2] == ["-c", "extension"]:
            assert args[2] == "install-file" and Path(args[-1]).name == package.name, (command, package.name)
            continue
        args = args[1:] if args[0] == "-q" else args
        assert args[:2] == ["-c", "fixed_function"], f"{block.id}: no way to run {command!r} here"
        if command not in _SHIPPED_RUNS:
            stub = tmp_path / "blender_c.py"
            stub.write_text(textwrap.dedent(CLI_STUB))
            env = _env(tmp_path)
            env.pop("BLENDER_USER_RESOURCES")
            _SHIPPED_RUNS[command] = subprocess.run(
                [sys.executable, "-I", str(stub), str(tmp_path / "user"), str(package), *args[2:]], cwd=scratch,
                capture_output=True, text=True, timeout=900, env=env)
        result = _SHIPPED_RUNS[command]
        assert result.returncode == 0, f"{block.id}: {command}: exit {result.returncode}\n{result.stderr[-3000:]}"
        assert "fixed_function: error" not in result.stderr, result.stderr[-3000:]
        if "--json" in args and args[args.index("--json") + 1] == "-":  # standard output is the summary alone
            summary = json.loads(result.stdout)
            if "--frames" in args:
                first, last = map(int, re.fullmatch(r"(-?\d+)-(-?\d+)", args[args.index("--frames") + 1]).groups())
                assert len(summary["frames"]) == last - first + 1, summary["frames"]


def _this_python(code: str) -> str:
    """A shell block with its ``.venv/bin/python`` as the interpreter running
    the suite: ``make test-4.5`` or ``make test-5.2`` on a fresh clone has
    made no ``.venv/bin/python`` (5.0's), and each Blender's suite runs the
    pages' commands on its own Blender."""
    import shlex
    return re.sub(r"(?<![\w./-])\.venv/bin/python(?![\w.])", lambda _match: shlex.quote(sys.executable), code)


def _run(block: Block, scratch: Path, tmp_path: Path, request) -> None:
    language = RUNNABLE[block.lang]
    if language == "shell" and re.search(r"^make ", block.code, re.M):
        if subprocess.run(["make", "-q", "setup"], cwd=scratch, capture_output=True).returncode != 0:
            pytest.skip("this environment is not the pinned one: make would rebuild it")
    if language == "shell":
        result = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", _this_python(block.code)], cwd=scratch,
                                capture_output=True,
                                text=True, timeout=3600 if block.kind == "slow" else 900, env=_env(tmp_path))
        assert result.returncode == 0, f"{block.id}: exit {result.returncode}\n{result.stdout[-2000:]}\n" \
                                       f"{result.stderr[-3000:]}"
    elif block.kind == "process":
        result = subprocess.run([sys.executable, "-c", block.code], cwd=scratch, capture_output=True, text=True,
                                timeout=600, env=_env(tmp_path))
        assert result.returncode == 0, f"{block.id}:\n{result.stdout[-2000:]}\n{result.stderr[-3000:]}"
    elif block.kind == "pytest":
        module = tmp_path / "test_doc_block.py"
        module.write_text(block.code)
        env = _env(tmp_path)
        env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "tests"), str(ROOT), env.get("PYTHONPATH", "")])
        result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "conftest",
                                 "--rootdir", str(tmp_path), str(module)], cwd=tmp_path, capture_output=True,
                                text=True, timeout=600, env=env)
        assert result.returncode == 0, f"{block.id}:\n{result.stdout[-3000:]}\n{result.stderr[-2000:]}"
    else:  # in this process, on Blender's startup file
        request.getfixturevalue("ff")
        import bpy
        bpy.ops.wm.read_homefile()
        try:
            exec(compile(block.code, block.id, "exec"), {"__name__": "__doc_block__"})
        finally:
            bpy.ops.wm.read_homefile(use_empty=True)


# --------------------------------------------------------------------------
# What the pages must name (the add-on installed)


SETTINGS = MANUAL / "settings.md"
PANELS = {"FixedFunctionMaterial": "Material > Fixed Function", "FixedFunctionLight": "Light > Fixed Function",
          "FixedFunctionScene": "Scene > Fixed Function"}


def _section(page: Path, heading: str) -> str:
    """The text of ``page`` under ``## heading``."""
    text = page.read_text()
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start:end if end > 0 else None]


def _default_text(prop) -> str:
    if prop.type == "BOOLEAN":
        return "on" if prop.default else "off"
    if prop.type == "ENUM":
        return prop.enum_items[prop.default].name
    if prop.type == "STRING":
        return prop.default or "empty"
    if getattr(prop, "is_array", False) and prop.array_length > 0:
        values = list(prop.default_array)
        return f"{values[0]:g}" if len(set(values)) == 1 else ", ".join(f"{v:g}" for v in values)
    return f"{prop.default:g}"


def _own_properties(cls) -> list:
    import bpy
    base = {p.identifier for p in bpy.types.PropertyGroup.bl_rna.properties}
    return [p for p in cls.bl_rna.properties if p.identifier not in base]


def test_settings_page_names_every_setting_with_its_name_and_default(ff):
    from bl_ext.user_default.fixed_function.addon import properties
    for cls in properties.classes:
        rows = {r[1].strip("`"): r for r in table(_section(SETTINGS, PANELS[cls.__name__]), "Setting")}
        assert len(_own_properties(cls)) >= 6, cls.__name__  # the scan sees the settings
        for prop in _own_properties(cls):
            assert prop.identifier in rows, f"{PANELS[cls.__name__]}: no row for `{prop.identifier}`"
            name, _identifier, gl_name, default, meaning = rows[prop.identifier]
            assert name.startswith(prop.name), (prop.identifier, name, prop.name)
            assert gl_name and meaning, prop.identifier
            assert re.match(re.escape(_default_text(prop)) + r"(\s|$)", default.replace("`", "")), \
                (prop.identifier, default, _default_text(prop))
        extra = set(rows) - {p.identifier for p in _own_properties(cls)}
        assert not extra, f"rows for settings that do not exist: {extra}"


def _operators():
    """The add-on's operators, as bpy.ops sees them."""
    import bpy
    from bl_ext.user_default.fixed_function import addon
    return [getattr(bpy.ops.fixed_function, cls.bl_idname.split(".")[1]) for cls in addon.classes
            if issubclass(cls, bpy.types.Operator)]


def _idname(op) -> str:
    return op.idname_py()


def _op_properties(op) -> list:
    return [p for p in op.get_rna_type().properties if p.identifier != "rna_type"]


def test_every_setting_and_operator_has_a_description(ff):
    from bl_ext.user_default.fixed_function.addon import properties
    missing = []
    owners = [(cls.__name__, _own_properties(cls)) for cls in properties.classes]
    for op in _operators():
        if not op.get_rna_type().description.strip():
            missing.append(_idname(op))
        owners.append((_idname(op), _op_properties(op)))
    for owner, props in owners:
        for prop in props:
            if not prop.description.strip():
                missing.append(f"{owner}.{prop.identifier}")
            if prop.type == "ENUM":
                missing += [f"{owner}.{prop.identifier}[{item.identifier}]" for item in prop.enum_items
                            if not item.description.strip()]
    assert not missing, f"no tooltip text: {missing}"


def test_every_operator_and_its_settings_are_in_the_manual(ff):
    text = "\n".join(p.read_text() for p in MANUAL.glob("*.md"))
    for op in _operators():
        assert _idname(op) in text, _idname(op)
        for prop in _op_properties(op):
            assert f"`{prop.identifier}`" in text, f"{_idname(op)}: `{prop.identifier}`"


def _manual_target(address: str) -> str | None:
    """Why a manual address does not open an existing page and section of
    the installed extension's own manual (the HTML it ships), and of the
    Markdown page that HTML is built from."""
    from urllib.parse import urlsplit
    from urllib.request import url2pathname
    installed_manual = Path(installed().__file__).parent / "manual"
    parts = urlsplit(address)
    if parts.scheme != "file":
        return f"{address} is not a file of the installed manual"
    file = Path(url2pathname(parts.path))
    if not file.is_relative_to(installed_manual):
        return f"{file} is not in the installed manual ({installed_manual})"
    if not file.is_file():
        return f"no file {file}"
    if parts.fragment and f'id="{parts.fragment}"' not in file.read_text():
        return f"no section #{parts.fragment} in {file.name}"
    return resolve(MANUAL / "index.md", file.with_suffix(".md").name + (f"#{parts.fragment}" if parts.fragment else ""))


def test_the_manual_opens_from_the_installed_extension(ff):
    """No placeholder site: the manual's address is the installed copy's
    HTML, and every entry of the manual map opens a file and section there."""
    from bl_ext.user_default.fixed_function.addon import manual
    assert "website" not in tomllib.loads((ROOT / "blender_manifest.toml").read_text())
    assert manual.address() == (Path(ff.__file__).parent / "manual").as_uri() + "/"
    assert (Path(ff.__file__).parent / "manual" / "index.html").is_file()
    prefix, entries = manual.manual_map()
    assert entries and prefix == manual.address()
    for pattern, page in entries:
        assert _manual_target(prefix + page) is None, (pattern, _manual_target(prefix + page))
    assert _manual_target(manual.url(manual.NAVIGATION)) is None  # the preferences' link


def test_the_manual_address_check_can_fail(ff):
    from bl_ext.user_default.fixed_function.addon import manual
    assert "not a file" in _manual_target("https://fixed-function.invalid/docs/manual/settings.html")
    assert "no file" in _manual_target(manual.url("nothing.md"))
    assert "no section" in _manual_target(manual.url("settings.md#nothing"))
    assert "not in the installed manual" in _manual_target((ROOT / "manual" / "index.html").as_uri())


def test_right_click_online_manual_opens_each_settings_section(ff):
    """Through Blender's own lookup (wm.doc_view_manual): every setting and
    operator of the add-on opens an existing page and section."""
    from bl_operators.wm import WM_OT_doc_view_manual, _wm_doc_get_id
    from bl_ext.user_default.fixed_function.addon import properties
    ids = [f"{cls.__name__}.{p.identifier}" for cls in properties.classes for p in _own_properties(cls)]
    ids += [_idname(op) for op in _operators()]
    for doc_id in ids:
        rna = _wm_doc_get_id(doc_id, do_url=False)
        address = WM_OT_doc_view_manual._lookup_rna_url(rna, verbose=False)
        assert address is not None, f"{doc_id}: no manual entry"
        assert _manual_target(address) is None, (doc_id, _manual_target(address))


def test_each_panels_help_button_opens_its_section(ff):
    from bl_ext.user_default.fixed_function.addon import manual, panels

    class Layout:
        def operator(self, idname, **_options):
            self.idname, self.button = idname, SimpleNamespace(url=None)
            return self.button

    for cls in panels.classes:
        if not hasattr(cls, "draw_header_preset"):
            continue
        layout = Layout()
        cls.draw_header_preset(SimpleNamespace(layout=layout, manual_section=cls.manual_section), None)
        assert layout.idname == "wm.url_open" and layout.button.url == manual.url(cls.manual_section)
        assert cls.manual_section and _manual_target(layout.button.url) is None, cls.__name__
        heading = PANELS.get({"MATERIAL": "FixedFunctionMaterial", "DATA": "FixedFunctionLight",
                              "SCENE": "FixedFunctionScene"}[cls.__name__.split("_PT_")[0]])
        assert cls.manual_section == f"settings.md#{slug(heading)}", cls.__name__


# --------------------------------------------------------------------------
# The batch page


BATCH = MANUAL / "batch.md"


def _render_py(*args, tmp_path):
    env = _env(tmp_path)
    env.pop("BLENDER_USER_RESOURCES")
    return subprocess.run([sys.executable, str(ROOT / "render.py"), *args], cwd=tmp_path, capture_output=True,
                          text=True, timeout=600, env=env)


def test_batch_page_lists_every_option_help_prints(ff, tmp_path):
    result = _render_py("--help", tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr[-2000:]
    options = result.stdout.split("\noptions:\n", 1)[1]
    printed = {o for line in options.splitlines() if re.match(r"^ {2}-", line)
               for o in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", re.split(r"\s{2,}", line.strip(), maxsplit=1)[0])}
    documented = {o for row in table(BATCH, "Option") for o in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", row[0])}
    assert printed and printed <= documented, f"options --help prints that the page does not list: " \
                                              f"{sorted(printed - documented)}"
    assert documented <= printed, f"options the page lists that do not exist: {sorted(documented - printed)}"
    from bl_ext.user_default.fixed_function.addon import batch
    shipped = {o for action in batch.Batch().parser()._actions for o in action.option_strings}
    assert shipped == printed - {"--check"}, shipped ^ (printed - {"--check"})
    rows = {o: row[0] for row in table(BATCH, "Option") for o in re.findall(r"(?<![\w-])(--?[a-z][\w-]*)", row[0])}
    unlisted = [f"{action.option_strings[-1]} {choice}" for action in batch.Batch().parser()._actions
                if action.choices and action.option_strings for choice in action.choices
                if choice not in rows[action.option_strings[-1]]]
    assert not unlisted, f"choices the page does not list: {unlisted}"


def test_batch_page_lists_every_exit_status():
    statuses = {0}
    for module in ("batch.py", "batch_process.py"):  # the job's statuses, and the process's (interrupted)
        for node in ast.parse((ROOT / "addon" / module).read_text()).body:
            if not isinstance(node, ast.Assign):
                continue
            for target in node.targets:
                names = target.elts if isinstance(target, ast.Tuple) else [target]
                values = node.value.elts if isinstance(node.value, ast.Tuple) else [node.value]
                statuses |= {v.value for n, v in zip(names, values) if getattr(n, "id", "").startswith("EXIT_")}
    documented = {int(row[0]) for row in table(BATCH, "Status")}
    assert statuses == documented == {0, 1, 2, 130}, (statuses, documented)


def _fields(value, prefix="") -> set[str]:
    found = set()
    if isinstance(value, dict):
        for key, item in value.items():
            found.add(prefix + key)
            found |= _fields(item, prefix + key + ".")
    elif isinstance(value, list) and value and isinstance(value[0], dict):
        for item in value:
            found |= _fields(item, prefix[:-1] + "[].")
    return found


def test_batch_page_lists_every_json_field(ff, tmp_path):
    result = _render_py("lambert", "--resolution", "16x16", "--check", "--convert-principled", "--json", "-",
                        "-o", str(tmp_path / "f"), tmp_path=tmp_path)
    assert result.returncode == 0, result.stderr[-3000:]
    written = _fields(json.loads(result.stdout))
    documented = {row[0].strip("`") for row in table(BATCH, "Field")}
    assert written <= documented, f"fields of a real summary the page does not list: {sorted(written - documented)}"
    source = (ROOT / "addon" / "batch.py").read_text() + (ROOT / "render.py").read_text()
    last = {f: f.rsplit(".", 1)[-1] for f in documented - written}
    unknown = [f for f, name in last.items() if f'"{name}"' not in source and f"{name}=" not in source]
    assert not unknown, f"fields the page lists that the job never writes: {unknown}"


# --------------------------------------------------------------------------
# Troubleshooting: every message the code has


#: Where messages are made: calls whose text reaches a person, and the
#: functions that return a message.
MESSAGE_CALLS = {"append", "report", "poll_message_set", "label", "BatchError", "_say", "write", "print",
                 "setdefault", "SyncReport"}
MESSAGE_RETURNS = {"too_big", "advice", "colour_note", "message", "_interrupted_line", "shaping_limits",
                   "texture_source", "_coordinates", "image_pixels", "unchecked"}
MESSAGE_NAMES = {"reason", "message", "note", "problem"}
MESSAGE_FILES = {path: None for path in ["addon/sync.py", "addon/scene_state.py", "addon/batch.py", "addon/panels.py",
                                          "addon/handlers.py", "addon/material_setup.py", "addon/render_settings.py",
                                          "addon/shading.py", "addon/navigation/state.py", "render.py",
                                          *[f"addon/operators/{p.name}"
                                            for p in (ROOT / "addon/operators").glob("*.py")]]}
MESSAGE_FILES["nodes/osl.py"] = {"too_big"}  # the rest of it writes shader source
#: The render engine's report, and render.py --check's lines on any file.
MESSAGE_FILES.update({f"addon/engine/{name}.py": None for name in ("scene", "final", "draw", "camera", "textures")})
MESSAGE_FILES["devtools/check.py"] = None


def _strings(node) -> list[str]:
    found = []
    for sub in ast.walk(node):
        if isinstance(sub, ast.Constant) and isinstance(sub.value, str):
            found.append(sub.value)
    return found


def messages(path: Path, only: set[str] | None = None) -> set[str]:
    """The fixed parts of the messages ``path`` makes (in the functions
    ``only`` names, if given): phrases of 12 characters or more (a part
    between two filled-in values)."""
    tree = ast.parse(path.read_text())
    if only is not None:
        tree = ast.Module([n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name in only], [])
    texts = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            name = getattr(node.func, "attr", getattr(node.func, "id", ""))
            if name in MESSAGE_CALLS:
                for arg in [*node.args, *(k.value for k in node.keywords if k.arg in (None, "text", "error"))]:
                    texts += _strings(arg)
        elif isinstance(node, ast.FunctionDef) and node.name in MESSAGE_RETURNS:
            for sub in ast.walk(node):
                if isinstance(sub, ast.Return) and sub.value is not None:
                    texts += _strings(sub.value)
        elif isinstance(node, ast.Assign) and any(getattr(t, "id", "") in MESSAGE_NAMES for t in node.targets):
            texts += _strings(node.value)
    return {normalised(t) for t in texts if len(t.strip()) >= 12 and " " in t.strip() and "\n" not in t.strip()}


def test_troubleshooting_quotes_every_message():
    page = normalised((MANUAL / "troubleshooting.md").read_text())
    missing = sorted(f"{file}: {text!r}" for file, only in MESSAGE_FILES.items()
                     for text in messages(ROOT / file, only) if text not in page)
    assert not missing, "messages the troubleshooting page does not quote:\n" + "\n".join(missing)


def test_the_message_scan_finds_messages():
    found = messages(ROOT / "addon" / "batch.py")
    assert "has no view layer enabled for rendering" in found and "(--help lists the options)" in found


# --------------------------------------------------------------------------
# Every command the README shows, and the long ones other tests run


SUITE = "the test suite itself"
#: README commands no block runs as written -> the test that runs them, or
#: why only the suite does.
README_COMMANDS = {
    "make demo": "tests/test_examples.py::test_main_job_renders_every_figure",
    "make test": SUITE,
    "blender -c fixed_function": "the blocks that run it with arguments (doc-test: blender)",
    "make bench": "the slow block of docs/dev/benchmark.md (doc-test: slow)",
    "python bench/accuracy.py": SUITE + ": the main job per engine (tests/test_examples.py) and the measuring "
                                "tests it runs",
}
COMMAND_PREFIXES = ("make ", ".ci/", "python ", ".venv/bin/python ", "pytest ", "blender ")


def readme_commands() -> list[str]:
    """The commands the README shows: each line of its shell blocks, and
    each command quoted in its text (`make bench`, `python bench/run.py`)."""
    text = (ROOT / "README.md").read_text()
    found = [c for b in blocks(ROOT / "README.md") if RUNNABLE.get(b.lang) == "shell" for c in _commands(b.code)]
    for quoted in code_spans(prose(text)):
        command = " ".join(quoted.split())
        if command.startswith(COMMAND_PREFIXES):
            found.append(command)
    return list(dict.fromkeys(found))


def _run_by_a_block(command: str) -> bool:
    """Whether a block of some page runs ``command`` (a covered-by block
    counts: its test runs it)."""
    return any(command in _commands(b.code) for b in ALL_BLOCKS
               if RUNNABLE.get(b.lang) == "shell" and b.kind not in ("suite", "xfail"))


def test_every_command_the_readme_shows_is_run():
    commands = readme_commands()
    assert len(commands) >= 8, commands
    missing = [c for c in commands if not _run_by_a_block(c) and c not in README_COMMANDS]
    assert not missing, f"README commands nothing runs: {missing}"
    for command, where in README_COMMANDS.items():
        assert command in commands, f"README_COMMANDS names {command!r}, which the README no longer shows"
        if where.startswith("tests/"):
            assert _covering_test_exists(where), f"{command!r}: no {where}"


def test_the_command_check_can_fail():
    assert _run_by_a_block(".venv/bin/python render.py --list")
    assert not _run_by_a_block(".venv/bin/python render.py --no-such-option")


def _covered_command(test: str) -> list[str]:
    """The command of the block a page says ``test`` covers, as arguments
    (``.venv/bin/python`` is this interpreter)."""
    import shlex
    (block,) = [b for b in ALL_BLOCKS if b.kind == "covered-by" and b.arg == f"tests/test_docs.py::{test}"]
    (command,) = [c for c in _commands(block.code) if not SUITE_COMMANDS.match(c)]
    args = shlex.split(command)
    assert args[0] == ".venv/bin/python", command
    return [sys.executable, str(ROOT / args[1]), *args[2:]]


def test_the_corpus_command_on_the_startup_file(tmp_path):
    """``devtools/corpus.py`` as docs/dev/checking.md runs it: on Blender's
    startup file alone (the corpus itself is fetched, never committed)."""
    args = _covered_command("test_the_corpus_command_on_the_startup_file")
    summary = tmp_path / args[args.index("--json") + 1]
    summary.parent.mkdir(parents=True, exist_ok=True)
    result = subprocess.run(args, capture_output=True, text=True, timeout=600, cwd=tmp_path, env=_env(tmp_path))
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    (entry,) = json.loads(summary.read_text())
    assert entry["outcome"] == "checked" and entry["summary"]["frames"][0]["max_error"] <= 1e-4
    assert "1 files: 1 rendered, 1 checked, 0 failed" in result.stdout


def test_the_edit_benchmark_as_the_page_runs_it(tmp_path):
    """``bench/run.py --only-edits`` as docs/dev/benchmark.md runs it, into
    a copy of the committed results: objects lit alike share one group."""
    args = _covered_command("test_the_edit_benchmark_as_the_page_runs_it")
    shutil.copy(ROOT / "bench" / "results" / "results.json", tmp_path / "results.json")
    result = subprocess.run([*args, "--out", str(tmp_path)], capture_output=True, text=True, timeout=900,
                            cwd=tmp_path, env=_env(tmp_path))
    assert result.returncode == 0, result.stderr[-2000:]
    edits = {r["shade_model"]: r for r in json.loads((tmp_path / "results.json").read_text())["edits"]}
    assert edits["SMOOTH"]["modifier_groups"] == 1 and edits["PIXEL"]["modifier_groups"] == 0
    assert "SMOOTH edit: " in (tmp_path / "results.md").read_text()

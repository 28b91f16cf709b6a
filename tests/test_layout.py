"""The layout, read from the source: what the zip ships, what imports what.

The extension ships the add-on, not its verification: the float64 oracles
(``oracle/``) and the development tools stay out of the zip and no shipped
module imports them; the bpy-free folders (``core/``, ``oracle/``) import no
Blender module; no module imports itself through others (no import circle,
counting imports inside functions too); and no module takes another's
private names.  Needs no Blender: it reads files and runs Blender's own
extension tool as a process.
"""

from __future__ import annotations

import ast
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("__init__.py", "addon", "core", "nodes")
BLENDER = {"bpy", "mathutils", "bmesh", "gpu", "gpu_extras", "bl_math", "aud"}
#: Python files of the checkout, the environment left out.
SOURCES = [p for p in ROOT.rglob("*.py") if not {".venv", ".git", "out", "dist"} & set(p.relative_to(ROOT).parts)]


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _imports(path: Path) -> list[tuple[str, list[str], int]]:
    """Every import in ``path`` (inside functions too) as (absolute module,
    imported names, line), relative imports resolved within the checkout."""
    package = _module_name(path).split(".") if path.name == "__init__.py" else _module_name(path).split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found += [(alias.name, [], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = package[:len(package) - node.level + 1] if node.level else []
            module = ".".join(base + ([node.module] if node.module else []))
            found.append((module, [alias.name for alias in node.names], node.lineno))
    return found


def _internal(module: str, names: list[str], known: set[str], folder: str) -> list[str]:
    """The checkout's modules an import statement reaches (``from . import x``
    reaches x when x is a module; a script's ``import sibling`` its folder's
    module)."""
    if module not in known and f"{folder}.{module}" in known:
        module = f"{folder}.{module}"
    reached = [f"{module}.{n}" for n in names if f"{module}.{n}" in known]
    if module in known and (not reached or len(reached) < len(names)):
        reached.append(module)
    return reached


def test_bpy_free_folders_import_no_blender():
    for path in SOURCES:
        if path.relative_to(ROOT).parts[0] in ("core", "oracle"):
            roots = {module.split(".")[0] for module, _names, _line in _imports(path)}
            assert not roots & BLENDER, (path, roots & BLENDER)


def test_the_oracle_stands_apart_from_the_add_on():
    """The references import no add-on code, and shipped code imports no
    reference or development tool."""
    for path in SOURCES:
        top = path.relative_to(ROOT).parts[0]
        modules = {module for module, _names, _line in _imports(path)}
        if top == "oracle":
            assert not {m for m in modules if m.split(".")[0] in ("core", "nodes", "addon", "bl_ext")}, path
        if top in SHIPPED:
            assert not {m for m in modules if m.split(".")[0] in ("oracle", "devtools", "tests", "bench")}, path


def test_the_render_engine_imports_no_node_builder():
    """The render engine draws with no node tree: it reads the lighting from
    ``core/`` and Blender's data through ``addon/``, never from the node
    builders (``nodes/``), inside functions too."""
    for path in SOURCES:
        if path.relative_to(ROOT).parts[:2] == ("addon", "engine"):
            modules = {module for module, _names, _line in _imports(path)}
            assert not {m for m in modules if m.split(".")[0] == "nodes"}, (path, modules)


def test_no_import_circles():
    known = {_module_name(p) for p in SOURCES}
    def folder(p: Path) -> str:
        return _module_name(p.parent) if p.parent != ROOT else ""

    graph = {_module_name(p): {m for module, names, _line in _imports(p)
                               for m in _internal(module, names, known, folder(p))}
             for p in SOURCES}
    for edges in graph.values():
        edges.discard("")

    def cycle_from(start: str) -> list[str] | None:
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in sorted(graph.get(node, ())):
                if nxt == start:
                    return path + [start]
                if nxt not in seen and not start.startswith(nxt + ".") and not nxt.startswith(node + "."):
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
        return None

    circles = [c for c in (cycle_from(m) for m in sorted(graph)) if c]
    assert not circles, "import circles: " + "; ".join(" -> ".join(c) for c in circles[:5])


def test_no_private_names_across_modules():
    """``from x import _name`` or ``module._name`` of another module of the
    checkout (a test of a module may reach into it: not counted)."""
    known = {_module_name(p) for p in SOURCES}
    offences = []
    for path in SOURCES:
        if path.relative_to(ROOT).parts[0] == "tests":
            continue
        tree = ast.parse(path.read_text())
        aliases = {}
        for module, names, line in _imports(path):
            for name in names:
                if name.startswith("_") and not name.startswith("__") and module.split(".")[0] != "__future__":
                    offences.append(f"{path.relative_to(ROOT)}:{line} imports {module}.{name}")
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                for alias in node.names:
                    aliases[alias.asname or alias.name] = alias.name
            elif isinstance(node, ast.Import):
                for alias in node.names:
                    aliases[alias.asname or alias.name.split(".")[0]] = alias.name
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.attr.startswith("_")
                    and not node.attr.startswith("__") and node.value.id in aliases
                    and any(k.endswith(aliases[node.value.id]) for k in known)):
                offences.append(f"{path.relative_to(ROOT)}:{node.lineno} reads {node.value.id}.{node.attr}")
    assert not offences, "\n".join(offences)


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    from devtools import harness
    try:
        harness.extension_tool()
    except RuntimeError as error:
        pytest.skip(str(error))
    return harness.build_zip(tmp_path_factory.mktemp("zip"))


def test_the_zip_validates_and_ships_no_verification(package):
    from devtools import harness
    result = harness.run_extension_tool("validate", str(package))
    assert result.returncode == 0, result.stdout + result.stderr
    names = zipfile.ZipFile(package).namelist()
    assert "blender_manifest.toml" in names and "core/plan.py" in names and "nodes/material.py" in names
    for folder in ("oracle/", "devtools/", "tests/", "examples/", "bench/", "docs/", ".ci/", ".venv/"):
        assert not any(n.startswith(folder) for n in names), folder
    with zipfile.ZipFile(package) as archive:
        for name in names:
            if name.endswith(".py"):
                tree = ast.parse(archive.read(name).decode())
                roots = {alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import)
                         for alias in node.names}
                roots |= {(node.module or "").split(".")[0] for node in ast.walk(tree)
                          if isinstance(node, ast.ImportFrom) and node.level == 0}
                assert not roots & {"oracle", "devtools", "tests"}, name


def _bpy_free_tests() -> list[str]:
    """The bpy-free tier's modules, as the Makefile names them (BPY_FREE_TESTS)."""
    for line in (ROOT / "Makefile").read_text().splitlines():
        if line.startswith("BPY_FREE_TESTS :="):
            return line.partition(":=")[2].split()
    raise AssertionError("the Makefile names no BPY_FREE_TESTS")


def test_the_bpy_free_tests_run_without_blender(tmp_path):
    """A run of the bpy-free tier alone imports no Blender module and
    installs no extension (the conftest installs once a test needs bpy).
    This module is in the tier too, and is left out of the run it makes."""
    import subprocess
    import sys
    tests = [str(ROOT / name) for name in _bpy_free_tests() if name != "tests/test_layout.py"]
    assert len(tests) >= 3 and all(Path(name).is_file() for name in tests), tests
    script = ("import sys, pytest\n"
              f"code = pytest.main(['-q', '-p', 'no:cacheprovider', '-n', '0', *{tests!r}])\n"
              "sys.exit(code or (3 if {'bpy', 'gpu', 'mathutils'} & set(sys.modules) else 0))\n")
    result = subprocess.run([sys.executable, "-c", script], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]

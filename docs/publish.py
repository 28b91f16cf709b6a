"""Put the measured numbers into the docs, from the files that measured them.

    python docs/publish.py [--check]

A page never types a measured number: where it shows one, the text sits
between two markers and this script writes it from the committed results
of the benchmark and the accuracy run::

    <!-- generated: bench/results/results.md#backend -->
    ...written here...
    <!-- end generated -->

``FILE#TABLE`` copies one table of a generated Markdown file (TABLE: the
start of its first header cell, or ``summary`` for the closing list);
a bare NAME is one of :data:`SECTIONS`, written from the JSON results.
``--check`` changes nothing and exits 1 if any page's generated text
differs from what this script writes (a hand edit, or results newer than
the page), or names a file or table that does not exist.  Needs no Blender.
"""

from __future__ import annotations

import argparse
import ast
import json
import math
import re
import sys
from pathlib import Path
from typing import Callable

ROOT = Path(__file__).resolve().parent.parent
#: Every page with generated text (and every page the doc tests read).
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])
MARKER = re.compile(r"(<!-- generated: (?P<source>[^>]*?) -->\n)(?P<body>.*?)(<!-- end generated -->)", re.S)


class PublishError(Exception):
    """A marker names a file, table or section that does not exist."""


def _json(path: str) -> dict:
    file = ROOT / path
    if not file.is_file():
        raise PublishError(f"{path} does not exist (run the command that writes it)")
    return json.loads(file.read_text())


def tables(text: str) -> list[list[str]]:
    """The Markdown tables of ``text``, each as its lines, and the closing
    bullet list as a last entry named by its first line ('- ...')."""
    blocks, current = [], []
    for line in text.splitlines():
        if line.startswith("|") or (line.startswith("- ") and (not current or current[0].startswith("- "))):
            current.append(line)
        else:
            if current:
                blocks.append(current)
            current = []
    if current:
        blocks.append(current)
    return blocks


def table(path: str, name: str) -> str:
    """The table of ``path`` whose first header cell starts with ``name``
    (``summary``: the bullet list)."""
    file = ROOT / path
    if not file.is_file():
        raise PublishError(f"{path} does not exist (run the command that writes it)")
    for block in tables(file.read_text()):
        if name == "summary" and block[0].startswith("- "):
            return "\n".join(block) + "\n"
        if block[0].startswith("|") and block[0].strip("| ").lower().startswith(name.lower()):
            return "\n".join(block) + "\n"
    raise PublishError(f"{path} has no table starting {name!r}")


# --------------------------------------------------------------------------
# Sections written from the JSON results


def _row(rows: list[dict], **match) -> dict:
    found = [r for r in rows if all(r.get(k) == v for k, v in match.items())]
    if not found:
        raise PublishError(f"no benchmark row with {match}")
    return found[0]


def target(path: str, prefix: str) -> str:
    """The target the benchmark's summary line starting ``prefix`` states
    ("target < 1 s"), or ''."""
    for line in table(path, "summary").splitlines():
        if line.startswith("- " + prefix):
            found = re.search(r"\(target ([^)]*)\)", line)
            return found.group(1).replace("<=", "≤") if found else ""
    raise PublishError(f"{path} has no summary line starting {prefix!r}")


def constant(path: str, name: str):
    """A module-level constant of a source file, read without importing it."""
    tree = ast.parse((ROOT / path).read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == name for t in node.targets):
            return ast.literal_eval(node.value)
    raise PublishError(f"{path} has no constant {name}")


def headline() -> str:
    """The README's figures: accuracy against the oracle and Mesa, speed
    against the floors (with the benchmark's own targets)."""
    accuracy = _json("bench/results/accuracy.json")
    results = _json("bench/results/results.json")
    shade = _json("bench/results/shade_models.json")["shade_models"]
    h = accuracy["headline"]
    lines = ["| measure | last measured | bound or target |", "| --- | --- | --- |"]
    for engine in accuracy["main_job"]:
        m = h.get(f"main_job_{engine.lower()}")
        if m:
            lines.append(f"| main job, {engine}: worst of {m['figures']} figures against the float64 oracle "
                         f"| {m['max_error']:.1e}{'' if m['passed'] else ' (NOT all within the bound)'} "
                         f"| {m['bound']:g} |")
    if "mesa" in h:
        lines.append(f"| the oracle against Mesa's own fixed-function lighting ({h['mesa']['oracle_cases']} random "
                     f"cases) | {h['mesa']['oracle_max_difference']:.1e} "
                     f"| {constant('devtools/mesa_gl.py', 'TOLERANCE'):g} (Mesa is float32) |")
    svm = _row(results["renders"], group="lights", lights=8)
    lines.append(f"| SVM, 8 lights, 128 x 128, 1 sample: time / Cycles' constant-Emission floor "
                 f"| {svm['ratio']:.2f} x | |")
    for backend in ("SVM", "OSL"):
        r = _row(results.get("backends", []), backend=backend, lights=8, resolution=512)
        lines.append(f"| {backend}, 8 lights, 512 x 512: time / its own floor | {r['ratio']:.2f} x "
                     f"| {target('bench/results/results.md', f'{backend} 8 lights at 512x512')} |")
    smooth = [r for r in shade if r["model"] == "SMOOTH" and r["lights"] == 8]
    if smooth:
        corners = [r["corners"] for r in smooth]
        ratios = [r["ratio"] for r in smooth]
        lines.append(f"| Smooth (per vertex), 8 lights, spheres of {min(corners):,} to {max(corners):,} corners: "
                     f"time / floor | {min(ratios):.2f} to {max(ratios):.2f} x "
                     f"| {target('bench/results/shade_models.md', 'SMOOTH at 8 lights')} |")
    sync = results["timings"]["sync"]
    lines.append(f"| sync of 100 materials x 8 lights | {sync['first_sync_seconds']:.2f} s "
                 f"| {target('bench/results/results.md', 'sync of 100 materials')} |")
    lines.append(f"| no-op re-sync | {sync['noop_resync_seconds'] * 1e3:.1f} ms "
                 f"| {target('bench/results/results.md', 'no-op re-sync')} |")
    return "\n".join(lines) + f"\n\nAccuracy measured {accuracy['date']} on {accuracy['machine']}.\n"


def shading_rule() -> str:
    """Where the rule of ``addon/shading.py`` switches to OSL (square
    images, one sample), from its constant: arithmetic, not a measurement."""
    pixels = constant("addon/shading.py", "PIXELS")
    lines = ["| lights a material holds | OSL from (square image, 1 sample) |", "| --- | --- |", "| 1 | never |"]
    for lights in (2, 4, 8, 16, 64):
        side = math.ceil(math.sqrt(pixels * (lights + 2) / (lights - 1)))
        lines.append(f"| {lights} | {side} x {side} |")
    return "\n".join(lines) + "\n"


def main_job_table() -> str:
    """The main job's table per engine, from the accuracy run."""
    file = ROOT / "bench" / "results" / "accuracy.md"
    text = file.read_text() if file.is_file() else ""
    if not text:
        raise PublishError("bench/results/accuracy.md does not exist (run python bench/accuracy.py)")
    part = text.split("Numerical stress", 1)[0].split("\n", 2)[2]
    return part.strip() + "\n"


def tiers() -> str:
    """The test suite's tiers, timed by ``bench/tiers.py``."""
    data = _json("bench/results/tiers.json")
    lines = ["| tier | command | seconds | result |", "| --- | --- | --- | --- |"]
    for step in data["steps"]:
        lines.append(f"| {step['tier']} | `{step['command']}` | {step['seconds']:.0f} | {step['result']} |")
    failed = [f"- {step['tier']}: `{test}`" for step in data["steps"] for test in step.get("failed", [])]
    if failed:
        lines += ["", "Failed in that run:", "", *failed]
    return "\n".join(lines) + f"\n\nMeasured {data['date']} on {data['machine']}.\n"


def fresh_clone() -> str:
    """The default tier from a fresh clone, timed by ``bench/tiers.py``."""
    data = _json("bench/results/tiers.json")
    step = next((s for s in data["steps"] if s["tier"].startswith("default, fresh clone")), None)
    if step is None:
        raise PublishError("bench/results/tiers.json has no fresh-clone run (python bench/tiers.py)")
    return (f"From a fresh clone, `make test` (its environment created and installed first) took "
            f"{step['seconds'] / 60:.1f} minutes here, {data['machine']}, {data['date']}: {step['result']}.\n")


def _engine_table(index: int) -> list[str]:
    """The lines of ``bench/results/engine.md``'s table number ``index`` (0: frame
    seconds of every renderer, 1: where an engine frame's time goes)."""
    file = ROOT / "bench" / "results" / "engine.md"
    if not file.is_file():
        raise PublishError("bench/results/engine.md does not exist (run python bench/engine.py)")
    found = [block for block in tables(file.read_text()) if block[0].startswith("|")]
    if len(found) <= index:
        raise PublishError(f"bench/results/engine.md has no table {index + 1}")
    return found[index]


def engine_grid() -> str:
    """The render engine's benchmark: frame seconds of every renderer."""
    return "\n".join(_engine_table(0)) + "\n"


def engine_parts_target() -> str:
    """Where an engine frame's time goes at the target's size (1920x1080,
    131k triangles)."""
    header, rule, *rows = _engine_table(1)
    picked = [r for r in rows if r.startswith("| 1920x1080 |") and "| 131k |" in r]
    if not picked:
        raise PublishError("bench/results/engine.md has no 1920x1080 rows of 131k triangles")
    return "\n".join([header, rule, *picked]) + "\n"


def engine_figures() -> str:
    """Every figure by the engine and by the node path in Cycles, as
    ``python examples/engine_figures.py --size 64`` printed it (saved in
    ``bench/results/engine_figures.txt``)."""
    file = ROOT / "bench" / "results" / "engine_figures.txt"
    if not file.is_file():
        raise PublishError("bench/results/engine_figures.txt does not exist (run python examples/engine_figures.py "
                           "--size 64 > bench/results/engine_figures.txt)")
    lines = file.read_text().splitlines()
    start = next((i for i, line in enumerate(lines) if line.startswith("figure ")), None)
    end = next((i for i, line in enumerate(lines) if line.startswith("engine figures:")), None)
    if start is None or end is None or end < start:
        raise PublishError("bench/results/engine_figures.txt holds no table of examples/engine_figures.py")
    return "```text\n" + "\n".join(lines[start:end + 1]) + "\n```\n"


SECTIONS: dict[str, Callable[[], str]] = {"headline": headline, "shading-rule": shading_rule,
                                          "main-job": main_job_table, "tiers": tiers, "fresh-clone": fresh_clone,
                                          "engine-grid": engine_grid,
                                          "engine-parts-target": engine_parts_target,
                                          "engine-figures": engine_figures}


def generate(source: str) -> str:
    source = source.strip()
    if "#" in source:
        path, name = source.split("#", 1)
        return table(path.strip(), name.strip())
    if source not in SECTIONS:
        raise PublishError(f"unknown generated section {source!r} (known: {', '.join(SECTIONS)})")
    return SECTIONS[source]()


def publish(text: str) -> str:
    """``text`` with every generated part written afresh."""
    return MARKER.sub(lambda m: m.group(1) + generate(m.group("source")) + m.group(4), text)


def sources(text: str) -> list[str]:
    return [m.group("source").strip() for m in MARKER.finditer(text)]


def differences(pages=None) -> list[str]:
    """One line per page whose generated text is not what ``publish`` writes."""
    found = []
    for page in pages or PAGES:
        text = page.read_text()
        try:
            if publish(text) != text:
                found.append(f"{page.relative_to(ROOT)}: generated text differs (run python docs/publish.py)")
        except PublishError as error:
            found.append(f"{page.relative_to(ROOT)}: {error}")
    return found


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--check", action="store_true", help="change nothing; exit 1 if a page is out of date")
    args = parser.parse_args(argv)
    if args.check:
        found = differences()
        print("\n".join(found) or "every generated part is up to date")
        return 1 if found else 0
    status = 0
    for page in PAGES:
        text = page.read_text()
        try:
            new = publish(text)
        except PublishError as error:
            print(f"{page.relative_to(ROOT)}: {error}", file=sys.stderr)
            status = 1
            continue
        if new != text:
            page.write_text(new)
            print(f"wrote {page.relative_to(ROOT)}")
    return status


if __name__ == "__main__":
    sys.exit(main())

"""Accuracy: what the main job and the measuring tests report, in one file.

    python bench/accuracy.py [--out bench] [--engines CYCLES,EEVEE] [--size 128]

Runs the main job (``examples/main_job.py``) once per engine and the tests
that measure against the float64 oracle and against Mesa's own
fixed-function pipeline (each with its own bound, in the default tier),
and writes ``accuracy.json`` and ``accuracy.md``: the main job's table per
engine, every line those tests print with their outcome, and the worst
figures the manual quotes (``docs/publish.py`` splices them into the
pages).  Nothing here is typed by hand: a number in the manual that is not
in this file or in the benchmark's is not a measurement.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ElementTree
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

#: The tests whose printed lines are measurements (default tier).
MEASURING_TESTS = ("tests/test_mesa_oracle.py", "tests/test_scenes.py", "tests/test_stress.py",
                   "tests/test_vertex_lighting.py", "tests/test_color_texture.py", "tests/test_culling.py")
#: A printed difference from Mesa: ``max |Mesa - oracle| 2.8e-06``.
MESA = re.compile(r"max \|Mesa - [^|]*\|:? ([0-9.]+e[-+]\d+)")
#: A stress case's line: ``stress NAME max error 1.6e-09 (bound 1e-04), ...``.
STRESS = re.compile(r"^stress (?P<name>.+?)\s+(?:max error|interior max) (?P<value>[0-9.]+e[-+]\d+)")
#: Blender's own lines and pytest's section rules in a test's captured output.
NOISE = re.compile(r"^(-{5,}|STATUS|Info:|Fra:|Saved:|Time:|Warning:|Error:|\d\d:\d\d\.\d+ )")
COLUMNS = ("figure", "panels", "renderer", "RMS", "silhouette", "band px", "band %", "band max", "render s")


def machine() -> str:
    """The CPU model and core count, as the benchmark's host."""
    model = platform.processor() or platform.machine()
    try:
        model = next(line.split(":", 1)[1].strip() for line in Path("/proc/cpuinfo").read_text().splitlines()
                     if line.startswith("model name"))
    except (OSError, StopIteration):
        pass
    return f"{model}, {os.cpu_count()} cores, {platform.system()}"


def bpy_version(python: str) -> str:
    result = subprocess.run([python, "-c", "import importlib.metadata as m; print(m.version('bpy'))"],
                            capture_output=True, text=True)
    return result.stdout.strip() or "unknown"


def main_job(engine: str, size: int, workdir: Path) -> dict:
    """The main job's summary for one engine (its exit status too)."""
    out = workdir / f"main_{engine.lower()}"
    result = subprocess.run([sys.executable, str(ROOT / "examples" / "main_job.py"), "--engine", engine,
                             "--size", str(size), "--out", str(out)], capture_output=True, text=True)
    summary = json.loads((out / "summary.json").read_text()) if (out / "summary.json").exists() else {}
    summary["exit_status"] = result.returncode
    for figure in summary.get("figures", {}).values():
        figure.pop("image", None)  # a path in a temporary folder
    return summary


def measuring_tests(workdir: Path) -> list[dict]:
    """Each test of MEASURING_TESTS: its id, outcome and printed lines."""
    report = workdir / "tests.xml"
    subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={report}",
                    "-o", "junit_logging=system-out", *MEASURING_TESTS], cwd=ROOT, capture_output=True, text=True)
    rows = []
    for case in ElementTree.parse(report).getroot().iter("testcase"):
        outcome = "passed"
        for kind in ("failure", "error", "skipped"):
            if case.find(kind) is not None:
                outcome = {"failure": "failed", "error": "error", "skipped": "skipped"}[kind]
        out = case.find("system-out")
        lines = [line.strip() for line in (out.text or "").splitlines() if line.strip()] if out is not None else []
        lines = [line for line in lines if not NOISE.match(line)]
        rows.append({"test": f"{case.get('classname', '').replace('.', '/')}.py::{case.get('name')}",
                     "outcome": outcome, "seconds": float(case.get("time", 0.0)), "lines": lines})
    return rows


def headline(results: dict) -> dict:
    """The worst figures the manual quotes, from the measurements above."""
    figures = {}
    for engine, summary in results["main_job"].items():
        rows = summary.get("figures", {})
        if rows:
            figures[f"main_job_{engine.lower()}"] = {
                "max_error": max(f["max_error"] for f in rows.values()),
                "silhouette_max_error": max(f["silhouette_max_error"] for f in rows.values()),
                "bound": summary.get("bound"), "figures": len(rows),
                "passed": all(f["passed"] for f in rows.values()) and summary["exit_status"] == 0}
    mesa = [(float(m.group(1)), row["test"]) for row in results["tests"] for line in row["lines"]
            for m in [MESA.search(line)] if m and "shininess 0" not in line]
    oracle_cases = [row for row in results["tests"] if "test_mesa_oracle.py::test_oracle_matches_mesa" in row["test"]]
    if mesa:
        figures["mesa"] = {"max_difference": max(v for v, _t in mesa),
                           "oracle_max_difference": max((v for v, t in mesa if "test_mesa_oracle" in t), default=None),
                           "oracle_cases": len(oracle_cases), "lines": len(mesa)}
    figures["tests"] = {"passed": sum(r["outcome"] == "passed" for r in results["tests"]),
                        "failed": sum(r["outcome"] in ("failed", "error") for r in results["tests"]),
                        "skipped": sum(r["outcome"] == "skipped" for r in results["tests"])}
    return figures


def backend(test: str) -> str:
    """SVM or OSL, from a test id's parameters (the ``backend`` fixture)."""
    match = re.search(r"\[(svm|osl)\b", test)
    return match.group(1).upper() if match else "SVM"


def markdown(results: dict) -> str:
    lines = [f"Measured {results['date']} on {results['machine']}, bpy {results['bpy']}, "
             f"by `python bench/accuracy.py`.", ""]
    for engine, summary in results["main_job"].items():
        figures = summary.get("figures", {})
        lines += [f"Main job, {engine} ({summary.get('size')} px panels; bound {summary.get('bound', 0):g}; "
                  f"exit status {summary['exit_status']}):", "",
                  "| " + " | ".join(COLUMNS) + " |", "| " + " | ".join("---" for _ in COLUMNS) + " |"]
        for name, f in figures.items():
            lines.append(f"| {name} | {len(f['panels'])} | {f['max_error']:.2e} | {f['rms_error']:.2e} "
                         f"| {f['silhouette_max_error']:.2e} | {f['band_pixels']} | {100 * f['band_fraction']:.2f}% "
                         f"| {f['band_max_error']:.2e} | {f['render_seconds']:.3f} |")
        lines.append("")
    stress = [(m.group("name").strip(), backend(row["test"]), m.group("value"), row["outcome"])
              for row in results["tests"] for line in row["lines"] for m in [STRESS.match(line)] if m]
    if stress:
        lines += ["Numerical stress (`tests/test_stress.py`, each case's max error against the oracle at the "
                  "render's own shading points; *float32 vs float64*: the oracle's own rays, interior pixels):",
                  "", "| case | backend | max error | outcome |", "| --- | --- | --- | --- |"]
        lines += [f"| {name} | {which} | {value} | {outcome} |" for name, which, value, outcome in stress]
        lines.append("")
    lines += ["Every line the measuring tests printed:", "", "| test | outcome | printed |", "| --- | --- | --- |"]
    for row in results["tests"]:
        printed = "<br>".join(line.replace("|", "\\|") for line in row["lines"]) or ""
        lines.append(f"| `{row['test']}` | {row['outcome']} | {printed} |")
    h = results["headline"]
    lines += ["", f"- tests: {h['tests']['passed']} passed, {h['tests']['failed']} failed, "
                  f"{h['tests']['skipped']} skipped"]
    if "mesa" in h:
        lines.append(f"- against Mesa: max difference {h['mesa']['max_difference']:.2e} over {h['mesa']['lines']} "
                     f"measurements (the oracle alone: {h['mesa']['oracle_max_difference']:.2e} over "
                     f"{h['mesa']['oracle_cases']} random cases)")
    for engine in results["main_job"]:
        m = h.get(f"main_job_{engine.lower()}")
        if m:
            lines.append(f"- main job, {engine}: worst figure {m['max_error']:.2e} (silhouettes "
                         f"{m['silhouette_max_error']:.2e}), bound {m['bound']:g}, {m['figures']} figures, "
                         f"{'all within' if m['passed'] else 'NOT all within'} the bound")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    parser.add_argument("--engines", default="CYCLES,EEVEE", help="main job engines, comma-separated")
    parser.add_argument("--size", type=int, default=128, help="the main job's panel size")
    parser.add_argument("--markdown-only", action="store_true",
                        help="rewrite accuracy.md from the committed accuracy.json, measuring nothing")
    args = parser.parse_args(argv)
    if args.markdown_only:
        results = json.loads((args.out / "accuracy.json").read_text())
        (args.out / "accuracy.md").write_text(markdown(results))
        return 0
    workdir = Path(tempfile.mkdtemp(prefix="ff-accuracy-"))
    results = {"date": datetime.date.today().isoformat(), "machine": machine(), "bpy": bpy_version(sys.executable),
               "main_job": {}}
    for engine in [e.strip().upper() for e in args.engines.split(",") if e.strip()]:
        print(f"main job, {engine}...", flush=True)
        results["main_job"][engine] = {**main_job(engine, args.size, workdir), "size": args.size}
    print("measuring tests...", flush=True)
    results["tests"] = measuring_tests(workdir)
    results["headline"] = headline(results)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "accuracy.json").write_text(json.dumps(results, indent=2) + "\n")
    (args.out / "accuracy.md").write_text(markdown(results))
    print(markdown(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

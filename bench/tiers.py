"""How long each tier of the checks takes here: the make targets and the
steps of ``.ci/run``, each run as its recipe runs it, one after another.

    python bench/tiers.py [--out bench] [--only TIER ...]

Writes ``tiers.json`` and ``tiers.md`` (the date, the machine, each tier's
command, seconds and pytest's closing line), which the contributor pages
include (``docs/publish.py``).  The recipes are run directly, not through
make, so a run never rebuilds an environment; a tier whose environment is
missing is recorded as not run.
"""

from __future__ import annotations

import argparse
import datetime
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "bench"))

from accuracy import bpy_version, machine  # noqa: E402

#: tier, the command a person types, what it runs (from the Makefile and .ci/run)
TIERS = [
    ("bpy-free", "make test-bpy-free",
     [".venv/bin/python", "-m", "pytest", "-q", "-n", "0", "tests/test_plan.py", "tests/test_engine_core.py",
      "tests/test_navigation_core.py", "tests/test_layout.py"]),
    ("default (5.0.1)", "make test", [".venv/bin/python", "-m", "pytest", "-q"]),
    ("default (5.2.3)", "make test-5.2", [".venv/5.2/bin/python", "-m", "pytest", "-q"]),
    ("slow (5.0.1)", "make test-slow", [".venv/bin/python", "-m", "pytest", "-q", "-m", "slow"]),
    ("main job, Cycles", "make demo", [".venv/bin/python", "examples/main_job.py", "--out", "{tmp}/demo"]),
    ("main job, EEVEE", ".venv/bin/python examples/main_job.py --engine EEVEE --out out/eevee",
     [".venv/bin/python", "examples/main_job.py", "--engine", "EEVEE", "--out", "{tmp}/eevee"]),
    #: the README's test command as a newcomer runs it: a clean clone of
    #: what is committed, whose environment make creates and installs first
    ("default, fresh clone (5.0.1)", "git clone ... && make test", ["make", "test"]),
]
FRESH_CLONE = "default, fresh clone (5.0.1)"


def last_line(text: str) -> str:
    """pytest's closing line without its '=' rule, or the main job's verdict."""
    lines = [line.strip("= ").strip() for line in text.splitlines() if line.strip()]
    for line in reversed(lines):
        if line.startswith("main job:") or " passed" in line or " failed" in line or " error" in line:
            return line
    return lines[-1] if lines else ""


def run(tier: str, shown: str, command: list[str], tmp: Path) -> dict:
    argv = [part.replace("{tmp}", str(tmp)) for part in command]
    cwd = ROOT
    print(f"{tier}: {shown}", flush=True)
    start = time.perf_counter()
    if tier == FRESH_CLONE:  # the clone's time counts: the whole of what a newcomer waits for
        cwd = tmp / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(cwd)], check=True)
    elif not (ROOT / argv[0]).exists():
        return {"tier": tier, "command": shown, "seconds": 0.0, "result": f"not run: no {argv[0]}", "status": None}
    result = subprocess.run(argv, cwd=cwd, capture_output=True, text=True)
    seconds = time.perf_counter() - start
    output = result.stdout + "\n" + result.stderr
    return {"tier": tier, "command": shown, "seconds": seconds, "status": result.returncode,
            "result": last_line(output) + ("" if result.returncode == 0 else f" (exit status {result.returncode})"),
            "failed": [line.split(" - ")[0].split(" ", 1)[1] for line in output.splitlines()
                       if line.startswith(("FAILED ", "ERROR "))]}


def markdown(data: dict) -> str:
    lines = [f"Measured {data['date']} on {data['machine']}, bpy {data['bpy']}, by `python bench/tiers.py`.", "",
             "| tier | command | seconds | result |", "| --- | --- | --- | --- |"]
    lines += [f"| {s['tier']} | `{s['command']}` | {s['seconds']:.0f} | {s['result']} |" for s in data["steps"]]
    failed = [f"- {s['tier']}: `{test}`" for s in data["steps"] for test in s.get("failed", [])]
    return "\n".join(lines + (["", "Failed:", "", *failed] if failed else [])) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    parser.add_argument("--only", nargs="*", choices=[t for t, _s, _c in TIERS],
                        help="run these tiers; the others keep their last measurement from --out")
    args = parser.parse_args(argv)
    tmp = Path(tempfile.mkdtemp(prefix="ff-tiers-"))
    last = args.out / "tiers.json"
    kept = {s["tier"]: s for s in json.loads(last.read_text())["steps"]} if args.only and last.exists() else {}
    steps = [run(tier, shown, command, tmp) if not args.only or tier in args.only else kept[tier]
             for tier, shown, command in TIERS if not args.only or tier in args.only or tier in kept]
    data = {"date": datetime.date.today().isoformat(), "machine": machine(),
            "bpy": bpy_version(str(ROOT / ".venv" / "bin" / "python")), "steps": steps}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "tiers.json").write_text(json.dumps(data, indent=2) + "\n")
    (args.out / "tiers.md").write_text(markdown(data))
    print(markdown(data))
    return 0 if all(s["status"] in (0, None) for s in steps) else 1


if __name__ == "__main__":
    sys.exit(main())

"""The farm's cost, measured: a 24-frame 1080p job through the Fixed
Function engine by the batch command alone (render.py, one process), then
as a Flamenco job on a real manager with one worker and with two (the bpy
route: each task one render.py process), in chunks; frames per second
and the farm's overhead per task.  Writes ``farm.md`` and ``farm.json``
to --out.

    .venv/bin/python bench/farm.py --out bench
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from devtools import farm, flamenco, harness  # noqa: E402

FRAMES, RESOLUTION, ENGINE = 24, "1920x1080", "FIXED_FUNCTION"


def batch_alone(blend: Path, out: Path) -> float:
    """The batch command alone: one process renders the 24 frames."""
    start = time.perf_counter()
    subprocess.run([sys.executable, str(ROOT / "render.py"), str(blend), "--frames", f"1-{FRAMES}",
                    "--engine", ENGINE, "--resolution", RESOLUTION, "-o", str(out / "f_####")],
                   check=True, capture_output=True, env={k: v for k, v in os.environ.items()
                                                         if k != "BLENDER_USER_RESOURCES"})
    return time.perf_counter() - start


def farm_job(root: Path, blend: Path, workers: int, chunk: int) -> dict:
    """The job on a fresh farm of ``workers`` (started and awake before the
    clock starts): the seconds from submission to completion, of which
    waiting for a worker to ask for work (an idle Flamenco worker asks
    every 20 s), and the tasks."""
    with farm.Farm(root) as flamenco_farm:
        for number in range(workers):
            flamenco_farm.add_worker(f"w{number + 1}")
        start = time.perf_counter()
        job_id = flamenco_farm.submit("bench", {
            "blendfile": str(blend), "frames": f"1-{FRAMES}", "chunk_size": chunk, "engine": ENGINE,
            "resolution": RESOLUTION, "render_output_path": str(root / "frames" / "f_######")})
        farm.wait_for("a task started", lambda: any(
            t["status"] != "queued" for t in flamenco_farm.api("GET", f"api/v3/jobs/{job_id}/tasks")["tasks"]),
            timeout=600, interval=0.1)
        started = time.perf_counter()
        flamenco_farm.wait_job(job_id, ("completed",), timeout=1800)
        end = time.perf_counter()
        tasks = len(flamenco_farm.tasks(job_id))
    frames = list((root / "frames").glob("f_*.png"))
    assert len(frames) == FRAMES, frames
    return {"seconds": end - start, "waiting": started - start, "rendering": end - started, "tasks": tasks}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = parser.parse_args()
    flamenco.build()
    work = Path(tempfile.mkdtemp(prefix="ff-bench-farm-"))
    harness.load_extension(work / "ext")
    blend = farm.animated_startup_blend(work / "shot.blend")
    subprocess.run([sys.executable, str(ROOT / "render.py"), "--list"], check=True, capture_output=True)  # installed
    rows = []
    alone = batch_alone(blend, work / "alone")
    rows.append({"how": "batch command alone (one process)", "workers": 1, "tasks": 1, "seconds": alone,
                 "waiting": 0.0, "rendering": alone})
    for workers, chunk in ((1, 24), (1, 6), (2, 6), (2, 12)):
        row = farm_job(work / f"farm-{workers}-{chunk}", blend, workers, chunk)
        rows.append({"how": f"Flamenco, {workers} worker{'s' if workers > 1 else ''}, chunks of {chunk}",
                     "workers": workers, **row})
    for row in rows:
        row["fps"] = FRAMES / row["rendering"]
        # One worker: the same frames on the same cores as the batch command alone, in tasks.
        row["overhead_per_task"] = (row["rendering"] - alone) / row["tasks"] if row["workers"] == 1 else None
    lines = [f"# The farm's cost ({FRAMES} frames, {RESOLUTION}, --engine {ENGINE})", "",
             f"{platform.node()}, {os.cpu_count()} cores shared with other work, {time.strftime('%Y-%m-%d')}; the "
             "bpy route (each task one render.py process). *Waiting*: from submission until a worker took the "
             "first task (an idle Flamenco worker asks for work every 20 s); *rendering*: from then to the job's "
             "completion, which the frames per second count; *overhead per task* (one worker): its rendering time "
             "beyond the batch command alone's, per task (each task starts Blender anew; the worker reports each "
             "frame and uploads its preview).", "",
             "| Run | Tasks | Waiting (s) | Rendering (s) | Frames per second | Overhead per task (s) |",
             "| --- | --- | --- | --- | --- | --- |"]
    lines.append(f"| {rows[0]['how']} | 1 | | {alone:.1f} | {rows[0]['fps']:.2f} | |")
    for r in rows[1:]:
        overhead = "" if r["overhead_per_task"] is None else f"{r['overhead_per_task']:.1f}"
        lines.append(f"| {r['how']} | {r['tasks']} | {r['waiting']:.1f} | {r['rendering']:.1f} | {r['fps']:.2f} | "
                     f"{overhead} |")
    (args.out / "farm.md").write_text("\n".join(lines) + "\n")
    (args.out / "farm.json").write_text(json.dumps({"rows": rows}, indent=2) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())

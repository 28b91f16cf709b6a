"""Run the batch job and its oracle check over a corpus of real files.

    python devtools/corpus.py PATH... [--engine CYCLES|EEVEE|FIXED_FUNCTION] [--resolution 64x64]
                              [--timeout 180] [--startup] [--json out.json]

Every .blend, .gltf and .glb under the PATHs (files or folders) goes
through ``render.py FILE --materials all --convert-principled --check``,
one frame (the file's current one) at a small resolution, each in its own
process with a time limit.  glTF assets are first imported with Blender's
own importer into Blender's startup scene (its Cube removed, its camera
aimed at the asset) and saved; a .blend without a camera gets a copy with
one aimed at what renders (the job refuses a scene without a camera);
``--startup`` adds Blender's startup file itself.  Those copies live in a
temporary folder, removed at the end: nothing fetched is kept here.

It prints how many files rendered, how many were checked (some pixel
compared), how many failed and why (one line each, grouped), and the worst
error against the oracle; ``--json`` writes every file's result.  Exit
status 1 if any file ended in an internal error or a timeout.
"""

from __future__ import annotations

import argparse
import collections
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SUFFIXES = (".blend", ".gltf", ".glb")

#: Run in a child process with bpy: prepare one input for the job.
PREPARE = r'''
import math, sys
import bpy
from mathutils import Vector

source, target = sys.argv[1], sys.argv[2]

def rendered_corners(scene, only=None):
    """World bounding-box corners of what renders as geometry (instances,
    collection instances and bones' children too), of ``only`` objects
    when given."""
    depsgraph = bpy.context.evaluated_depsgraph_get()
    corners = []
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type != "MESH" or (only is not None and obj.original not in only and not inst.is_instance):
            continue
        corners += [inst.matrix_world @ Vector(c) for c in obj.bound_box]
    return corners


def aim(scene, objects=None):
    """Point the scene camera at the bounds of what renders (of
    ``objects`` when given), from its own side."""
    corners = rendered_corners(scene, None if objects is None else set(objects))
    if not corners:
        return
    low = Vector([min(c[i] for c in corners) for i in range(3)])
    high = Vector([max(c[i] for c in corners) for i in range(3)])
    centre, radius = (low + high) / 2, max((high - low).length / 2, 1e-3)
    camera = scene.camera
    direction = camera.location - centre
    direction = direction.normalized() if direction.length > 1e-9 else Vector((0.0, -1.0, 0.3)).normalized()
    distance = radius / math.sin(min(camera.data.angle, 2.5) / 2) * 1.1
    camera.location = centre + direction * distance
    camera.rotation_euler = (centre - camera.location).to_track_quat("-Z", "Y").to_euler()
    camera.data.clip_start = min(camera.data.clip_start, distance / 100)
    camera.data.clip_end = max(camera.data.clip_end, distance + 2 * radius)

if source == "--startup":
    bpy.ops.wm.read_homefile()
    print("PREPARED startup")
elif source.lower().endswith((".gltf", ".glb")):
    bpy.ops.wm.read_homefile()
    bpy.data.objects.remove(bpy.data.objects["Cube"])
    before = set(bpy.data.objects)
    bpy.ops.import_scene.gltf(filepath=source)
    scene = bpy.context.scene
    if scene.camera is None:  # an asset that brought its own scene
        camera = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))
        scene.collection.objects.link(camera)
        scene.camera = camera
    aim(scene, [o for o in bpy.data.objects if o not in before and o.type == "MESH"])
    print("PREPARED imported")
else:
    bpy.ops.wm.open_mainfile(filepath=source, load_ui=False)
    scene = bpy.context.scene
    if scene.camera is not None:
        print("PREPARED as-is")
        sys.exit(0)
    camera = bpy.data.objects.new("Corpus Camera", bpy.data.cameras.new("Corpus Camera"))
    scene.collection.objects.link(camera)
    camera.location = (7.0, -7.0, 5.0)
    scene.camera = camera
    aim(scene)
    print("PREPARED camera added")
bpy.ops.wm.save_as_mainfile(filepath=target)
'''


def inputs(paths: list[Path]) -> list[Path]:
    """Every corpus file under ``paths``, sorted, each once."""
    found = []
    for path in paths:
        if path.is_dir():
            found += [p for p in path.rglob("*") if p.suffix.lower() in SUFFIXES and p.is_file()]
        elif path.suffix.lower() in SUFFIXES and path.is_file():
            found.append(path)
        else:
            raise SystemExit(f"corpus.py: error: not a .blend, .gltf or .glb file or a folder: {path}")
    return sorted(set(found))


def prepare(source: str, workdir: Path, index: int, timeout: float) -> tuple[Path | None, str]:
    """The .blend the job runs on (the file itself, or a prepared copy), and
    how it was prepared (or why it could not be)."""
    target = workdir / f"{index:04d}_{Path(source).stem[:60]}.blend"
    try:
        result = subprocess.run([sys.executable, "-c", PREPARE, source, str(target)], capture_output=True,
                                text=True, timeout=timeout, cwd=workdir)
    except subprocess.TimeoutExpired:
        return None, "preparing timed out"
    how = next((line.split(" ", 1)[1] for line in result.stdout.splitlines() if line.startswith("PREPARED ")), None)
    if result.returncode != 0 or how is None:
        last = (result.stderr.strip().splitlines() or ["no output"])[-1]
        return None, f"preparing failed: {last}"
    return (Path(source) if how == "as-is" else target), how


def run_job(blend: Path, args: argparse.Namespace, workdir: Path) -> dict:
    """render.py --check on one file: its status, summary and messages."""
    out = workdir / "frame.png"
    command = [sys.executable, str(ROOT / "render.py"), str(blend), "--materials", "all", "--convert-principled",
               "--check", "--resolution", args.resolution, "-o", str(out), "--json", "-"]
    if args.engine:
        command += ["--engine", args.engine]
    start = time.perf_counter()
    try:
        result = subprocess.run(command, capture_output=True, text=True, timeout=args.timeout, cwd=workdir)
    except subprocess.TimeoutExpired:
        return {"status": "timeout", "seconds": args.timeout}
    seconds = time.perf_counter() - start
    try:
        summary = json.loads(result.stdout) if result.stdout.strip() else None
    except json.JSONDecodeError:
        summary = None
    errors = [line.removeprefix("render.py: error: ") for line in result.stderr.splitlines()
              if line.startswith("render.py: error: ")]
    notes = [line for line in result.stderr.splitlines()
             if line.startswith("render.py: note: --check") or "not compared" in line or "not checked" in line]
    return {"status": result.returncode, "seconds": round(seconds, 2), "error": errors[-1] if errors else None,
            "notes": notes, "summary": summary}


def classify(entry: dict) -> str:
    """One word for the outcome: checked, nothing compared, not checked,
    comparison failed, over bound, not finite, refused (the job's own
    error), internal error, timeout, crashed, unprepared."""
    if entry.get("prepared") is None:
        return "unprepared"
    status, error = entry["status"], entry.get("error") or ""
    if status == "timeout":
        return "timeout"
    frames = ((entry.get("summary") or {}).get("frames")) or []
    if "internal error" in error:
        return "internal error"
    if status == 0:
        if (entry["summary"].get("check") or {}).get("not_checked"):
            return "not checked"
        if any(f.get("comparison_failed") for f in frames):
            return "comparison failed"
        return "checked" if any(f.get("compared_pixels") for f in frames) else "nothing compared"
    if "misses the bound" in error:
        return "over bound"
    if "not finite" in error:
        return "not finite"
    if status == 2:
        return "refused"
    return "failed" if error else "crashed"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("paths", nargs="*", type=Path, help=".blend, .gltf or .glb files, or folders of them")
    parser.add_argument("--engine", choices=("CYCLES", "EEVEE", "FIXED_FUNCTION"),
                        help="render engine (default: each file's)")
    parser.add_argument("--resolution", default="64x64", help="WIDTHxHEIGHT of the one frame (default 64x64)")
    parser.add_argument("--timeout", type=float, default=180.0, help="seconds per file (default 180)")
    parser.add_argument("--startup", action="store_true", help="also Blender's own startup file")
    parser.add_argument("--json", type=Path, help="write every file's result here")
    args = parser.parse_args(argv)
    files = [str(p) for p in inputs(args.paths)] + (["--startup"] if args.startup else [])
    if not files:
        parser.error("no corpus files given")
    workdir = Path(tempfile.mkdtemp(prefix="ff-corpus-"))
    results = []
    try:
        for index, source in enumerate(files):
            blend, how = prepare(source, workdir, index, args.timeout)
            entry = {"file": source, "prepared": how if blend is not None else None}
            if blend is None:
                entry.update(status="unprepared", error=how)
            else:
                entry.update(run_job(blend, args, workdir))
            entry["outcome"] = classify(entry)
            results.append(entry)
            worst = _worst([entry])
            measured = f"  max error {worst[0]:.2e}" if worst else ""
            why = f"  ({entry['error']})" if entry.get("error") else ""
            print(f"[{index + 1}/{len(files)}] {entry['outcome']:16s} {Path(source).name}{measured}{why}", flush=True)
    finally:
        shutil.rmtree(workdir, ignore_errors=True)
    print(report(results))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1, default=str))
    return 1 if any(r["outcome"] in ("internal error", "timeout", "crashed") for r in results) else 0


def _left_out(notes: list[str]) -> set[str]:
    """What a file's check left out, one clause each, numbers as N (so that
    files group by reason)."""
    clauses = set()
    for note in notes:
        note = re.sub(r"^(render\.py: note: )?(--check: )?(frame -?\d+: )?", "", note)
        for clause in note.split("; "):
            if re.search(r"not compared|not checked|nothing compared", clause):
                clauses.add(re.sub(r"\d+(\.\d+)?(e[+-]\d+)?", "N", clause))
    return clauses


def _worst(results: list[dict]) -> tuple[float, str] | None:
    """The largest max error any checked frame measured, and its file."""
    found = [(f["max_error"], r["file"]) for r in results for f in ((r.get("summary") or {}).get("frames") or [])
             if isinstance(f.get("max_error"), float) and math.isfinite(f["max_error"])]
    return max(found) if found else None


def report(results: list[dict]) -> str:
    """The counts, the reasons, the worst error."""
    outcomes = collections.Counter(r["outcome"] for r in results)
    rendered = sum(1 for r in results if r.get("status") == 0 or r["outcome"] in ("over bound", "not finite"))
    lines = [f"{len(results)} files: {rendered} rendered, {outcomes['checked']} checked, "
             f"{sum(n for o, n in outcomes.items() if o not in ('checked', 'nothing compared', 'not checked'))}"
             f" failed", "outcomes: " + ", ".join(f"{n} {o}" for o, n in outcomes.most_common())]
    reasons = collections.Counter((r["outcome"], r.get("error") or "") for r in results
                                  if r["outcome"] not in ("checked", "nothing compared"))
    for (outcome, reason), count in reasons.most_common():
        lines.append(f"  {count:4d} {outcome}: {reason or '-'}")
    notes = collections.Counter(clause for r in results for clause in _left_out(r.get("notes", ())))
    for note, count in notes.most_common(12):
        lines.append(f"  {count:4d} files: {note}")
    worst = _worst(results)
    if worst:
        lines.append(f"worst max error: {worst[0]:.3e} ({worst[1]})")
    by_engine = collections.defaultdict(list)
    for r in results:
        summary = r.get("summary") or {}
        for f in summary.get("frames") or []:
            if isinstance(f.get("max_error"), float):
                by_engine[summary.get("engine")].append(f["max_error"])
    for engine, errors in sorted(by_engine.items()):
        lines.append(f"  {engine}: {len(errors)} frames checked, max {max(errors):.3e}, median "
                     f"{sorted(errors)[len(errors) // 2]:.3e}")
    return "\n".join(lines)


if __name__ == "__main__":
    os.environ.pop("BLENDER_USER_RESOURCES", None)
    sys.exit(main())

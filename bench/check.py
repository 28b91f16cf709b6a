"""`make bench-check`: the README's headline speed ratios measured again,
briefly, through the shipped zip, and compared with the committed ones.

    python bench/check.py [--rounds 2] [--repeats 5] [--update] [--json PATH]

The extension is built and installed from its zip as a script user's bpy
module installs it (``package_install_files``, not ``harness.load_extension``),
so a backend that works only with something of this checkout's tools (the
OSL compiler's workaround, once) is measured as users get it.  Each measure
is a ratio to a floor measured beside it in the same process, as
``bench/run.py`` measures (``timing.Bench.timed``: each render followed by a
render of the same scene with one constant Emission material); the sync's
floor is plain bpy work of the same kind (``sync_floor``).  A measure's ratio
is the median, over ``--rounds`` rounds of ``--repeats`` pairs, of each
render's time over its floor's right after: on a loaded machine the two of
a pair see the same load, and of the estimators tried this one moved least
between repeated runs (docs/dev/benchmark.md#the-check).

Each ratio is compared with the committed one in ``bench/results/check.json``: the
check fails where it is more than its margin (``MARGINS``, a factor either
way) off.  ``--update`` writes this run as the committed one: run it with
more rounds, and commit it with the README figures it goes with.
"""

from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from devtools import harness  # noqa: E402

BASELINE = ROOT / "bench" / "results" / "check.json"
SYNC_SCENES = 3  # scenes of 100 materials x 8 lights built and synced a round (each beside its floor)
NOOP_SYNCS = 10  # no-op re-syncs of each
SMALL_IMAGE_PAIRS = 4  # times --repeats for the 128 x 128 renders (tens of ms each: more pairs, little time)
#: What each measure is, and the README's "In figures" row it stands for.
MEASURES = {
    "svm_8_128": "SVM, 8 lights, 128 x 128, 1 sample: time / its floor",
    "svm_8_512": "SVM, 8 lights, 512 x 512: time / its floor",
    "osl_8_512": "OSL, 8 lights, 512 x 512: time / its own (OSL) floor",
    "smooth_8_96x48": "Smooth (per vertex), 8 lights, the 96 x 48 sphere (18,240 corners), 128 x 128: time / floor",
    "sync_100x8": "sync of 100 materials x 8 lights: time / the sync floor (100 trees of 40 nodes)",
    "noop_resync": "no-op re-sync of that scene: time / the sync floor of one tree",
}
#: The factor (either way) a ratio may move from the committed one before
#: the check fails: over twice (in log terms) the largest spread seen between
#: four repeated runs on this machine under load (1.08 to 1.22 x,
#: docs/dev/benchmark.md#the-check), and well under the OSL backend's loss
#: when its compiler did not load (over 3 x).
MARGINS = {"svm_8_128": 1.5, "svm_8_512": 1.5, "osl_8_512": 1.5, "smooth_8_96x48": 1.5,
           "sync_100x8": 1.5, "noop_resync": 1.5}


def install(workdir: Path):
    """The extension built and installed from its zip into a fresh user
    folder, as a script user installs it; its module."""
    import importlib
    os.environ["BLENDER_USER_RESOURCES"] = str(workdir / "user")
    package = harness.build_zip(workdir / "dist")
    import bpy
    result = bpy.ops.extensions.package_install_files(filepath=str(package), repo="user_default",
                                                      enable_on_install=True)
    if result != {"FINISHED"}:
        raise RuntimeError(f"installing {package} failed: {result}")
    return importlib.import_module(harness.MODULE)


def uses_osl_shader(scene) -> bool:
    """Whether every fixed-function material of ``scene`` feeds Cycles from
    its generated OSL Script node (said beside the OSL ratio)."""
    materials = {s.material for o in scene.objects for s in getattr(o, "material_slots", ()) if s.material}
    materials = [m for m in materials if m.fixed_function.enabled]
    for material in materials:
        links = material.node_tree.get_output_node("CYCLES").inputs["Surface"].links
        if not links or links[0].from_node.bl_idname != "ShaderNodeScript":
            return False
    return bool(materials)


def sync_floor(count: int, nodes: int = 40) -> float:
    """Seconds plain bpy takes to build ``count`` node trees of ``nodes``
    Math nodes, each linked to the one before, and remove them: the kind of
    work a sync does (RNA calls from Python), timed beside it."""
    import bpy
    start = time.perf_counter()
    made = []
    for i in range(count):
        material = bpy.data.materials.new(f"Sync floor {i}")
        tree = material.node_tree
        previous = None
        for _ in range(nodes):
            node = tree.nodes.new("ShaderNodeMath")
            node.inputs[1].default_value = 0.5
            if previous is not None:
                tree.links.new(previous.outputs[0], node.inputs[0])
            previous = node
        made.append(material)
    for material in made:
        bpy.data.materials.remove(material)
    return time.perf_counter() - start


def _pairs(times: list[float], floor_times: list[float]) -> dict:
    """A measure's timed runs, each beside the floor's run that came right
    after it, as ratios: under load both of a pair see much the same
    machine, so their ratio moves less than either time (the median of these
    moved least between repeated runs here; the fastest of each, most)."""
    return {"pairs": [t / f for t, f in zip(times, floor_times)], "times": times, "floor_times": floor_times}


def measure_round(bench, repeats: int) -> dict[str, dict]:
    """Every measure once: its pairs' ratios and the times they came from."""
    import shade_models
    from timing import many_materials_scene

    from bl_ext.user_default.fixed_function.addon import sync
    out: dict[str, dict] = {}
    for name, resolution, osl in (("svm_8_128", 128, False), ("svm_8_512", 512, False), ("osl_8_512", 512, True)):
        scene = bench.scene(lights=8, resolution=resolution, osl=osl)
        bench.repeats = repeats * (SMALL_IMAGE_PAIRS if resolution == 128 else 1)
        timing = bench.timed(scene, keep_times=True)
        out[name] = _pairs(timing["times"], timing["floor_times"])
        if osl:
            out[name]["osl_shader"] = uses_osl_shader(scene)
    scene, _sphere = shade_models.build(bench, "SMOOTH", (96, 48), 8)
    bench.repeats = repeats * SMALL_IMAGE_PAIRS
    with shade_models.no_sync_handler(bench.bpy):
        timing = bench.timed(scene, keep_times=True)
    bench.repeats = repeats
    out["smooth_8_96x48"] = _pairs(timing["times"], timing["floor_times"])
    syncs, floors, noops, noop_floors = [], [], [], []
    for _ in range(SYNC_SCENES):
        scene = many_materials_scene()
        start = time.perf_counter()
        report = sync.sync_scene(scene)
        syncs.append(time.perf_counter() - start)
        floors.append(sync_floor(100))
        if report.rebuilt != 100:
            raise RuntimeError(f"the sync rebuilt {report.rebuilt} materials, not 100")
        for _ in range(NOOP_SYNCS):
            start = time.perf_counter()
            again = sync.sync_scene(scene)
            noops.append(time.perf_counter() - start)
            noop_floors.append(sync_floor(1))
            if again.changed:
                raise RuntimeError("a second sync of an unchanged scene changed it")
    out["sync_100x8"] = _pairs(syncs, floors)
    out["noop_resync"] = _pairs(noops, noop_floors)
    return out


def compare(ratios: dict[str, float], committed: dict[str, float]) -> list[str]:
    """One line per measure more than its margin off the committed ratio."""
    failed = []
    for name, ratio in ratios.items():
        if name not in committed:
            failed.append(f"{name}: {ratio:.3f}, nothing committed to compare with (run with --update)")
            continue
        factor = ratio / committed[name]
        if abs(math.log(factor)) > math.log(MARGINS[name]):
            failed.append(f"{name}: {ratio:.3f} against the committed {committed[name]:.3f} "
                          f"({factor:.2f} x, beyond {MARGINS[name]:.2f} x either way): {MEASURES[name]}")
    return failed


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--rounds", type=int, default=2, help="times the whole set is measured")
    parser.add_argument("--repeats", type=int, default=5, help="renders of each scene and of its floor a round")
    parser.add_argument("--update", action="store_true", help=f"write this run as the committed one ({BASELINE.name})")
    parser.add_argument("--json", type=Path, help="also write this run's figures here")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    workdir = Path(tempfile.mkdtemp(prefix="ff-bench-check-"))
    install(workdir)
    from timing import Bench
    bench = Bench(args.repeats, workdir)
    rounds = []
    for index in range(args.rounds):
        rounds.append(measure_round(bench, args.repeats))
        print(f"bench-check: round {index + 1}: " + ", ".join(
            f"{n} {statistics.median(r['pairs']):.3f}" for n, r in rounds[-1].items()), flush=True)
    ratios = {name: statistics.median(p for r in rounds for p in r[name]["pairs"]) for name in MEASURES}
    osl_shader = all(r["osl_8_512"]["osl_shader"] for r in rounds)
    run = {"date": datetime.date.today().isoformat(), "machine": f"{platform.machine()}, {os.cpu_count()} cores",
           "rounds": args.rounds, "repeats": args.repeats, "ratios": ratios, "osl_shader": osl_shader,
           "raw": [{n: {"times": r[n]["times"], "floor_times": r[n]["floor_times"]} for n in MEASURES} for r in rounds],
           "seconds": time.perf_counter() - start}
    if args.json:
        args.json.write_text(json.dumps(run, indent=2) + "\n")
    if args.update:
        BASELINE.write_text(json.dumps(run, indent=2) + "\n")
        print(f"bench-check: wrote {BASELINE.relative_to(ROOT)} ({run['seconds']:.0f} s)")
        return 0
    committed = json.loads(BASELINE.read_text())["ratios"] if BASELINE.is_file() else {}
    for name in MEASURES:
        print(f"  {name:16s} {ratios[name]:7.3f}  committed {committed.get(name, float('nan')):7.3f}  "
              f"margin {MARGINS[name]:.2f} x  ({MEASURES[name]})")
    if not osl_shader:
        print("  note: the OSL scene rendered without its generated shader (nodes/osl.unavailable() says why)")
    failed = compare(ratios, committed)
    for line in failed:
        print(f"bench-check: FAILED {line}", file=sys.stderr)
    print(f"bench-check: {'FAILED' if failed else 'OK'}, {len(MEASURES) - len(failed)} of {len(MEASURES)} within "
          f"their margins ({run['seconds']:.0f} s)")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: what fog, the alpha test and blending cost over the opaque
frame, in each backend, against the floor, in the same run.

    python bench/after_lighting.py [--resolution 256] [--lights 8] [--repeats 3] [--rounds 2]
                                   [--backends svm,osl,eevee,engine] [--out bench/results]

One scene (a Blinn-Phong sphere over an opaque ground plane, lit by
``--lights`` point lights) in four variants that change only the sphere's
material or the scene's fog: *opaque* (as today), *fog* (Linear, over the
whole depth range), *alpha test* (alpha 0.75, GEQUAL 0.5: every fragment
passes, so the image is the opaque one's and the difference is the test's
cost), *blend* (alpha 0.5, Alpha blend over the ground).  Each variant is
synced, then timed in each backend beside its floor (the same scene with one
constant Emission material), interleaved (``timing.Bench.timed``), in
``--rounds`` rounds: the ratio to the floor, and that ratio over the opaque
variant's (what the feature costs).  Each image is compared with the oracle's at the pixel centres
away from the surfaces' edges, where one surface order is certain.
Not a test: timings on a shared machine are noisy.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from devtools import harness  # noqa: E402

BACKENDS = ("svm", "osl", "eevee", "engine")
VARIANTS = ("opaque", "fog", "alpha test", "blend")


def build(lights: int, resolution: int):
    """The scene and the sphere's material (the one the variants change)."""
    from devtools import scenes
    scene = harness.new_scene()
    scene.fixed_function.cull_threshold = 0.0
    scenes.add_camera(scene, location=(0.0, -7.0, 2.5), target=(0.0, 0.0, 0.2), lens=40)
    sphere = scenes.ff_material("Bench", model="BLINN_PHONG", diffuse=(0.7, 0.5, 0.3), specular=(0.8,) * 3,
                                shininess=32.0)
    ground = scenes.ff_material("Ground", diffuse=(0.4, 0.45, 0.5), specular=(0.2,) * 3, shininess=8.0)
    scenes.add_sphere(scene, sphere, location=(0.0, 0.0, 0.5), segments=32, rings=16)
    scenes.add_plane(scene, ground, location=(0.0, 0.0, -0.5), size=6.0, subdivisions=4)
    rng = np.random.default_rng(1)
    for i in range(lights):
        angle = 2 * math.pi * i / lights
        colour = tuple(rng.uniform(0.3, 1.0, 3) / max(1.0, lights / 4.0))
        scenes.add_light(scene, "POINT", location=(3.0 * math.cos(angle), 3.0 * math.sin(angle), 2.5),
                         name=f"L{i:02d}", color=colour, quadratic_attenuation=0.05, ambient=(0.05, 0.05, 0.05))
    harness.configure_exact_render(scene, resolution, resolution)
    return scene, sphere


def set_variant(scene, material, variant: str) -> None:
    """Only what the variant names differs from the opaque scene."""
    import bpy
    ff, settings = material.fixed_function, scene.fixed_function
    settings.fog_mode = "LINEAR" if variant == "fog" else "NONE"
    settings.fog_start, settings.fog_end, settings.fog_color = 4.0, 12.0, (0.5, 0.6, 0.7)
    ff.alpha = {"alpha test": 0.75, "blend": 0.5}.get(variant, 1.0)
    ff.alpha_test, ff.alpha_reference = ("GEQUAL", 0.5) if variant == "alpha test" else ("NONE", 0.0)
    ff.blend = "ALPHA" if variant == "blend" else "OPAQUE"
    bpy.ops.fixed_function.sync()


def set_backend(scene, backend: str) -> None:
    from bl_ext.user_default.fixed_function.addon import compat
    scene.render.engine = {"svm": "CYCLES", "osl": "CYCLES", "eevee": compat.EEVEE,
                           "engine": "FIXED_FUNCTION"}[backend]
    scene.cycles.shading_system = backend == "osl"


def error(image: np.ndarray, reference) -> float:
    from devtools import compare
    colour, coverage, ambiguous = reference
    compared = compare.interior_mask(coverage == 1) & ~ambiguous
    return float(np.abs(image[..., :3] - colour)[compared].max())


def measure(bench, scene, material, backends, variants, rounds: int) -> list[dict]:
    """Each variant in each backend, ``rounds`` times, the variants' order
    reversed every other round (so that no variant is always measured
    first, or last, on the machine's load): the median of the rounds'
    seconds and ratios."""
    from devtools import oracle_adapter
    runs: dict[tuple[str, str], list[dict]] = {}
    for round_ in range(rounds):
        for variant in variants if round_ % 2 == 0 else variants[::-1]:
            set_variant(scene, material, variant)
            reference = oracle_adapter.oracle_scene(scene).render() if round_ == 0 else None
            for backend in backends:
                set_backend(scene, backend)
                timing = bench.timed(scene, first_is_compile=backend == "eevee")
                image = timing.pop("image")
                if reference is not None:
                    timing["max_error"] = error(image, reference)
                runs.setdefault((backend, variant), []).append(timing)
                print(f"  round {round_ + 1} {backend:7s} {variant:11s} {timing['seconds']:.4f} s  "
                      f"ratio {timing['ratio']:6.3f}", flush=True)
    rows = []
    for (backend, variant), timings in runs.items():
        rows.append({"backend": backend, "variant": variant, "max_error": timings[0]["max_error"],
                     "seconds": statistics.median(t["seconds"] for t in timings),
                     "floor_seconds": statistics.median(t["floor_seconds"] for t in timings),
                     "ratio": statistics.median(t["ratio"] for t in timings),
                     "ratios": [t["ratio"] for t in timings]})
    opaque = {r["backend"]: r["ratio"] for r in rows if r["variant"] == "opaque"}
    for r in rows:
        r["over_opaque"] = r["ratio"] / opaque[r["backend"]] if r["backend"] in opaque else None
    order = {name: k for k, name in enumerate(VARIANTS)}
    return sorted(rows, key=lambda r: (order[r["variant"]], BACKENDS.index(r["backend"])))


def markdown(rows: list[dict], args: argparse.Namespace) -> str:
    lines = ["# Fog, the alpha test and blending: their cost over the opaque frame",
             "",
             f"`python bench/after_lighting.py --resolution {args.resolution} --lights {args.lights} "
             f"--repeats {args.repeats} --rounds {args.rounds}`: a sphere over a ground plane, "
             f"{args.lights} point lights, {args.resolution} x {args.resolution}, 1 sample; each cell is the "
             "frame's time over its floor's (one constant Emission material, measured beside it; the "
             "median of the rounds), then that ratio over the opaque frame's (the feature's cost); the "
             "last column the largest error against the oracle at the pixel centres (EEVEE's blend: the "
             "sphere's back half seen through its front, which EEVEE sorts by object, not by fragment).",
             "",
             "| backend | variant | seconds | / floor | / opaque | max error |",
             "| --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        over = f"{r['over_opaque']:.2f}" if r["over_opaque"] is not None else "-"
        lines.append(f"| {r['backend']} | {r['variant']} | {r['seconds']:.4f} | {r['ratio']:.2f} | {over} "
                     f"| {r['max_error']:.1e} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--resolution", type=int, default=256)
    parser.add_argument("--lights", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--backends", default=",".join(BACKENDS))
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = parser.parse_args(argv)
    backends = [b for b in args.backends.split(",") if b]
    variants = [v for v in args.variants.split(",") if v]
    unknown = set(backends) - set(BACKENDS) | set(variants) - set(VARIANTS)
    if unknown:
        parser.error(f"unknown: {', '.join(sorted(unknown))}")
    from timing import Bench
    with tempfile.TemporaryDirectory() as workdir:
        harness.load_extension(Path(workdir))
        bench = Bench(args.repeats, Path(workdir))
        scene, material = build(args.lights, args.resolution)
        rows = measure(bench, scene, material, backends, variants, args.rounds)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "after_lighting.json").write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()},
                                                             "rows": rows}, indent=1))
    (args.out / "after_lighting.md").write_text(markdown(rows, args))
    print(markdown(rows, args))
    return 0


if __name__ == "__main__":
    harness.exit_process(main())

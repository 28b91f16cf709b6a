"""Benchmark rows for the shade models: run time against error.

PIXEL, SMOOTH and FLAT on a UV sphere at five tessellation levels and on a
dense sphere of about 100k vertices, with 1, 8 and 64 lights: the render
time as a ratio to the floor (interleaved, as every row of ``bench/run.py``),
the Geometry Nodes evaluation time per frame (the object's re-evaluation with
the modifier, less the same without it), and the error against the per-pixel
oracle at the pixel centres (how Gouraud loses the highlight on coarse
meshes and converges as the mesh refines).

    python bench/shade_models.py [--repeats 3] [--quick] [--out bench]

writes ``shade_models.json``, ``shade_models.md`` and ``shade_models.png``
beside ``results.*``; ``bench/run.py`` (``make bench``) runs it too.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "bench")]

from devtools import harness  # noqa: E402

#: (segments, rings) of the UV spheres; the last has 448 x 223 + 2 = 99,906 vertices.
TESSELLATION = ((6, 3), (12, 6), (24, 12), (48, 24), (96, 48))
DENSE = (448, 224)
MODELS = ("PIXEL", "SMOOTH", "FLAT")
MODEL_COLOURS = {"PIXEL": (1.0, 1.0, 1.0), "SMOOTH": (0.2, 0.6, 1.0), "FLAT": (0.9, 0.4, 0.1)}


def build(bench, model: str, tessellation: tuple[int, int], lights: int, resolution: int = 128,
          emission_sampling: str = "AUTO"):
    """A sphere lit by ``lights`` point lights around it, Blinn-Phong with a
    sharp highlight (the hardest case for Gouraud).  ``emission_sampling``
    is Cycles' setting for the material and the floor's (Blender's default
    AUTO puts every triangle of an emissive material in the light tree)."""
    from devtools import scenes
    bpy = bench.bpy
    scene = harness.new_scene()
    scene.fixed_function.cull_threshold = 0.0
    scenes.add_camera(scene, location=(0.0, -5.0, 1.0), target=(0.0, 0.0, 0.0), lens=50)
    from timing import ring_lit_sphere
    sphere = ring_lit_sphere(scene, tessellation, lights, model)
    mat = sphere.active_material
    harness.configure_exact_render(scene, resolution, resolution)
    bpy.ops.fixed_function.sync()
    floor = bpy.data.materials.get("Floor") or bpy.data.materials.new("Floor")  # Bench.timed's floor
    for material in (mat, floor):
        material.cycles.emission_sampling = emission_sampling
    return scene, sphere


@contextlib.contextmanager
def no_sync_handler(bpy):
    """The add-on's depsgraph handler off: swapping in the floor material
    would otherwise re-sync (and take the modifier off, then build it again)."""
    from bl_ext.user_default.fixed_function.addon import handlers
    handler_on = handlers.on_depsgraph_update in bpy.app.handlers.depsgraph_update_post
    if handler_on:
        bpy.app.handlers.depsgraph_update_post.remove(handlers.on_depsgraph_update)
    try:
        yield
    finally:
        if handler_on:
            bpy.app.handlers.depsgraph_update_post.append(handlers.on_depsgraph_update)


def evaluation_ms(bench, scene, obj, repeats: int) -> float:
    """Milliseconds the object's re-evaluation takes with its generated
    modifier, less without it (median each): the per-frame Geometry Nodes cost."""
    from bl_ext.user_default.fixed_function.nodes import vertex_lighting
    mods = vertex_lighting.generated_modifiers(obj)
    if not mods:
        return 0.0
    layer = scene.view_layers[0]

    def timed() -> float:
        values = []
        for _ in range(repeats):
            obj.update_tag(refresh={"DATA"})
            start = time.perf_counter()
            layer.update()
            values.append(time.perf_counter() - start)
        return statistics.median(values)

    with no_sync_handler(bench.bpy):  # time the evaluation, not the add-on's update handler
        with_modifier = timed()
        mods[0].show_viewport = False
        without = timed()
        mods[0].show_viewport = True
        layer.update()
    return max(0.0, with_modifier - without) * 1e3


def rows(bench, quick: bool = False) -> list[dict]:
    """Every shade model on every mesh with 1, 8 and 64 lights; then the
    dense mesh at 8 lights with emission sampling off (the cause of most of
    the dense mesh's render time)."""
    from devtools import oracle_adapter
    out = []
    meshes = list(TESSELLATION[::2] if quick else TESSELLATION) + [DENSE]
    configurations = [(t, n, "AUTO") for t in meshes for n in (1, 8, 64)] + [(DENSE, 8, "NONE")]
    for tessellation, lights, sampling in configurations:
        reference = None
        for model in MODELS:
            scene, sphere = build(bench, model, tessellation, lights, emission_sampling=sampling)
            if reference is None:  # the per-pixel oracle at the pixel centres, of this mesh
                reference = oracle_adapter.oracle_scene(scene).render(1)
            with no_sync_handler(bench.bpy):
                timing = bench.timed(scene)
            image = timing.pop("image")
            hit = (image[..., 3] > 0.5) & (reference[1] > 0)
            err = np.abs(image[..., :3] - reference[0]).max(axis=-1)[hit]
            corners = len(sphere.data.loops)
            ms = evaluation_ms(bench, scene, sphere, bench.repeats)
            label = f"{model} {tessellation[0]}x{tessellation[1]} {lights} lights" + (
                "" if sampling == "AUTO" else " emission sampling off")
            row = {"group": "shade_models", "label": label, "emission_sampling": sampling,
                   "model": model, "segments": tessellation[0], "rings": tessellation[1],
                   "vertices": len(sphere.data.vertices), "corners": corners, "lights": lights, **timing,
                   "gn_ms": ms, "max_error": float(err.max()), "rms_error": float(np.sqrt(np.mean(err ** 2)))}
            print(f"  {row['label']:32s} ratio {row['ratio']:6.3f}  GN {ms:8.2f} ms  "
                  f"max {row['max_error']:.2e}  rms {row['rms_error']:.2e}", flush=True)
            out.append(row)
    return out


def markdown(rows_: list[dict]) -> str:
    lines = ["| shade model | sphere | corners | lights | ratio to floor | GN ms per frame | max error vs per-pixel "
             "| RMS |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows_:
        sampling = "" if r.get("emission_sampling", "AUTO") == "AUTO" else " (emission sampling off)"
        lines.append(f"| {r['model']} | {r['segments']}x{r['rings']}{sampling} | {r['corners']} | {r['lights']} | "
                     f"{r['ratio']:.3f} | {r['gn_ms']:.1f} | {r['max_error']:.2e} | {r['rms_error']:.2e} |")
    smooth8 = [r for r in rows_ if r["model"] == "SMOOTH" and r["lights"] == 8
               and r.get("emission_sampling", "AUTO") == "AUTO"]
    dense8 = [r for r in smooth8 if r["segments"] == DENSE[0]]
    if smooth8:
        lines.append("")
        lines.append(f"- SMOOTH at 8 lights: {min(r['ratio'] for r in smooth8):.3f} to "
                     f"{max(r['ratio'] for r in smooth8):.3f} x the floor (target <= 1.2)")
    if dense8:
        r = dense8[0]
        per = r["gn_ms"] * 100_000 / r["corners"]
        lines.append(f"- Geometry Nodes, {r['corners']} corners x 8 lights: {r['gn_ms']:.1f} ms per frame "
                     f"({per:.1f} ms per 100k corners; target < 50 ms for 100k corners x 8 lights)")
    return "\n".join(lines) + "\n"


def plot(rows_: list[dict], path: Path, width: int = 1100, height: int = 480) -> None:
    """Left: error against the per-pixel oracle (log) over corners (log), per
    model and light count (dot size); right: Geometry Nodes ms per frame
    against corners x lights (log-log)."""
    import OpenImageIO as oiio
    image = np.full((height, width, 3), 0.08, np.float32)
    buf = oiio.ImageBuf(image)
    def text(x, y, s, size=14, colour=(0.85, 0.85, 0.85)):
        oiio.ImageBufAlgo.render_text(buf, int(x), int(y), s, size, "", colour)

    def panel(x0, x1, y0, y1, points, xlabel, ylabel):
        if not points:
            return
        xs = np.log10([p[0] for p in points])
        ys = np.log10([max(p[1], 1e-9) for p in points])
        ax0, ax1 = math.floor(xs.min()), math.ceil(xs.max()) + (1 if xs.max() == xs.min() else 0)
        ay0, ay1 = math.floor(ys.min()), math.ceil(ys.max()) + (1 if ys.max() == ys.min() else 0)
        oiio.ImageBufAlgo.render_line(buf, x0, y1, x1, y1, (0.7, 0.7, 0.7))
        oiio.ImageBufAlgo.render_line(buf, x0, y0, x0, y1, (0.7, 0.7, 0.7))
        def to(lx, ly):
            return x0 + (lx - ax0) / (ax1 - ax0) * (x1 - x0), y1 - (ly - ay0) / (ay1 - ay0) * (y1 - y0)

        for e in range(ay0, ay1 + 1):
            text(x0 - 50, to(ax0, e)[1] + 5, f"1e{e}")
        for e in range(ax0, ax1 + 1):
            text(to(e, ay0)[0] - 12, y1 + 20, f"1e{e}")
        for (_x, _y, colour, size), lx, ly in zip(points, xs, ys):
            px, py = to(lx, ly)
            oiio.ImageBufAlgo.render_box(buf, int(px) - size, int(py) - size, int(px) + size, int(py) + size,
                                         colour, True)
        text(x0 + 60, y1 + 42, xlabel)
        text(x0, y0 - 10, ylabel)

    rows_ = [r for r in rows_ if r.get("emission_sampling", "AUTO") == "AUTO"]
    left = [(r["corners"], r["max_error"], MODEL_COLOURS[r["model"]], {1: 2, 8: 4, 64: 6}[r["lights"]]) for r in rows_]
    panel(80, 480, 40, 400, left, "corners (log)", "max error vs per-pixel oracle")
    right = [(r["corners"] * r["lights"], r["gn_ms"], MODEL_COLOURS[r["model"]], 4) for r in rows_
             if r["model"] != "PIXEL" and r["gn_ms"] > 0]
    panel(620, 980, 40, 400, right, "corners x lights (log)", "Geometry Nodes ms per frame")
    for i, (model, colour) in enumerate(MODEL_COLOURS.items()):
        oiio.ImageBufAlgo.render_box(buf, 1000, 60 + i * 24 - 10, 1010, 60 + i * 24, colour, True)
        text(1018, 60 + i * 24, model, 14, colour)
    text(1000, 150, "size: 1/8/64", 12)
    text(1000, 166, "lights", 12)
    buf.write(str(path), "uint8")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = parser.parse_args(argv)
    workdir = Path(tempfile.mkdtemp(prefix="ff-bench-"))
    harness.load_extension(workdir)
    from timing import Bench
    bench = Bench(args.repeats, workdir)
    measured = rows(bench, args.quick)
    write(measured, args.out)
    print(markdown(measured))
    return 0


def write(measured: list[dict], out: Path) -> None:
    """The rows as ``shade_models.json`` and ``shade_models.md``, and the plot."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "shade_models.json").write_text(json.dumps({"shade_models": measured}, indent=2, default=float))
    (out / "shade_models.md").write_text(markdown(measured))
    plot(measured, out / "shade_models.png")


if __name__ == "__main__":
    sys.exit(main())

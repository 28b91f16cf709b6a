"""Benchmark: run time against error.

    python bench/run.py [--repeats 5] [--quick] [--no-eevee] [--only-backends] [--only-timings] [--only-edits]
                        [--out bench]

Every time is the median of ``--repeats`` renders, each interleaved with a
render of the *floor* (the same scene with one constant Emission material,
same resolution and samples) in the same process, and reported as a ratio
to it: absolute times drift on shared machines, ratios measured side by
side much less.  Errors (max and RMS over all pixels) are against the
float64 oracle supersampled 8 x 8 per pixel, so samples per pixel trade time
for edge error.  Writes ``results.json``, ``results.md`` and ``plot.png``.
"""

from __future__ import annotations

import argparse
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
from timing import REFERENCE_GRID, Bench, many_materials_scene  # noqa: E402


def culling_rows(bench: Bench, thresholds) -> list[dict]:
    """64 far, strongly attenuated lights: how many each threshold keeps, the
    time saved and the max error on every pixel (oracle with every light,
    at the render's own shading points)."""
    from devtools.compare import compare_render
    rows = []
    for threshold in thresholds:
        scene = bench.scene(lights=64, far_lights=True, culling=threshold, resolution=96)
        from bl_ext.user_default.fixed_function.nodes.material import light_node_count
        kept = light_node_count(bench.bpy.data.materials["Bench"])
        timing = bench.timed(scene)
        timing.pop("image")
        result = compare_render(scene, bench.workdir / "cull.exr", raycast=False)
        row = {"label": f"cull {threshold:.5f}", "group": "culling", "threshold": threshold, "lights_kept": kept,
               **timing, "max_error": result["aov_max_all"],
               "under_threshold": result["aov_max_all"] < max(threshold, 1e-4)}
        print(f"  culling      threshold {threshold:.5f} kept {kept:2d}/64 ratio {row['ratio']:6.3f} "
              f"max error {row['max_error']:.2e}", flush=True)
        rows.append(row)
    return rows


def principled_rows(bench: Bench, samples, resolution: int = 64) -> list[dict]:
    """What a user would pick instead: Principled BSDF lit by the same lights as
    real Blender lights, path traced; noise = RMS against a 1024-sample render."""
    bpy = bench.bpy
    scene = bench.scene(lights=8, resolution=resolution)
    floor_timing = bench.timed(scene)
    ours_seconds = floor_timing["seconds"]
    mat = bpy.data.materials["Bench"]
    mat.fixed_function.enabled = False
    bsdf = mat.node_tree.nodes["Principled BSDF"]
    bsdf.inputs["Base Color"].default_value = (0.7, 0.5, 0.3, 1.0)
    bsdf.inputs["Roughness"].default_value = 0.3
    for obj in scene.objects:
        if obj.type == "LIGHT":
            obj.data.energy = 150.0
    scene.cycles.max_bounces = 12
    scene.cycles.filter_width = 1.5
    scene.cycles.samples = 1024
    reference, _ = bench._render(scene)
    rows = [{"label": "ours 1 spp", "group": "principled", "samples": 1, "seconds": ours_seconds,
             "ratio": floor_timing["ratio"], "noise_rms": 0.0}]
    floor, saved = bench._with_floor_material(scene)
    for spp in samples:
        times, floor_times, noise = [], [], []
        for seed in range(bench.repeats):  # each Principled render beside a floor render at 1 spp
            bench._set_floor(saved, floor, False)
            scene.cycles.samples, scene.cycles.seed = spp, seed + 1
            image, seconds = bench._render(scene)
            times.append(seconds)
            noise.append(float(np.sqrt(np.mean((image[..., :3] - reference[..., :3]) ** 2))))
            bench._set_floor(saved, floor, True)
            scene.cycles.samples = 1
            floor_times.append(bench._render(scene)[1])
        bench._set_floor(saved, floor, False)
        seconds = statistics.median(times)
        row = {"label": f"Principled {spp} spp", "group": "principled", "samples": spp, "seconds": seconds,
               "ratio": seconds / statistics.median(floor_times), "noise_rms": statistics.median(noise)}
        print(f"  principled   {spp:4d} spp  ratio {row['ratio']:7.2f}  noise rms {row['noise_rms']:.2e}", flush=True)
        rows.append(row)
    return rows


def backend_rows(bench: Bench, configurations=((8, 128), (1, 512), (8, 512), (64, 512))) -> list[dict]:
    """SVM (the node tree) against OSL (the generated shader) on Cycles CPU:
    each scene's time, as a ratio to the floor rendered with the same
    shading system and to the SVM floor, and its first render's extra time
    over the median, the time of the same scene at 16 x 16 (what each render
    pays before shading: OSL compiles its shaders in every render) and the
    first sync's (building the trees; OSL: also writing and compiling the
    shader)."""
    rows = []
    for n, resolution in configurations:
        timings = {}
        for backend in ("SVM", "OSL"):
            scene = bench.scene(lights=n, resolution=resolution, osl=backend == "OSL")
            timings[backend] = dict(bench.timed(scene, first_is_compile=True), sync_seconds=bench.sync_seconds)
            image = timings[backend].pop("image")
            # What every render pays before shading pixels (OSL compiles its
            # shaders in each render): the same scene at 16 x 16.
            scene.render.resolution_x = scene.render.resolution_y = 16
            timings[backend]["start_seconds"] = statistics.median(bench._render(scene)[1] for _ in range(3))
            scene.render.resolution_x = scene.render.resolution_y = resolution
            if resolution <= 128:  # the 8 x 8 oracle at 512 x 512 would take minutes
                err = np.abs(image[..., :3] - bench.reference(scene, ("lights", n, resolution)))
                timings[backend].update(max_error=float(err.max()), rms_error=float(np.sqrt(np.mean(err ** 2))))
        for backend, t in timings.items():
            row = {"label": f"{backend} {n} lights {resolution}px", "group": "backend", "backend": backend,
                   "lights": n, "resolution": resolution, **t,
                   "ratio_svm_floor": t["seconds"] / timings["SVM"]["floor_seconds"]}
            print(f"  backend      {row['label']:24s} {t['seconds']:.4f} s  ratio {t['ratio']:6.3f} "
                  f"(to the SVM floor {row['ratio_svm_floor']:6.3f})  first render +{t['compile_seconds']:.3f} s, "
                  f"16x16 render {t['start_seconds']:.3f} s, sync {t['sync_seconds']:.3f} s", flush=True)
            rows.append(row)
    return rows


def emission_sampling_rows(bench: Bench) -> list[dict]:
    """What emission sampling None (the generated materials' setting) saves
    over Cycles' default (Auto puts every triangle of an emissive,
    non-constant material in the light tree): 8 lights, 128 x 128, plus a
    131,072-triangle sphere."""
    from devtools import scenes
    rows = []
    for mode in ("NONE", "AUTO"):
        scene = bench.scene(lights=8, resolution=128)
        mat = bench.bpy.data.materials["Bench"]
        scenes.add_sphere(scene, mat, location=(1.5, 0.0, 0.3), radius=0.5, segments=512, rings=256, name="Dense")
        bench.bpy.ops.fixed_function.sync()
        mat.cycles.emission_sampling = mode
        t = bench.timed(scene)
        t.pop("image")
        rows.append({"label": f"emission sampling {mode}", "group": "emission", "mode": mode, **t})
        print(f"  emission     {mode:5s} {t['seconds']:.4f} s  ratio {t['ratio']:6.3f}", flush=True)
    return rows


def timing_rows(bench: Bench) -> dict:
    from bl_ext.user_default.fixed_function.addon import sync
    from devtools import oracle_adapter
    import oracle
    bpy = bench.bpy
    out = {}
    # the oracle's throughput
    scene = bench.scene(lights=8, resolution=128)
    ref = oracle_adapter.oracle_scene(scene)
    start = time.perf_counter()
    surface = oracle.cast_camera_rays(ref.mesh, ref.camera, np.array([[0.5, 0.5]]))
    cast = time.perf_counter() - start
    start = time.perf_counter()
    oracle.shade_surface(surface, ref.materials, ref.lights_per_material, ref.scene, ref.camera.matrix)
    shade = time.perf_counter() - start
    pixel_lights = int(surface.hit.sum()) * 8
    out["oracle"] = {"ray_cast_seconds": cast, "shade_seconds": shade,
                     "pixel_lights_per_second": pixel_lights / shade}
    # sync of 100 materials x 8 lights (every material built before the
    # lights came: all rebuilt; the median of 3 such scenes), then no-op re-syncs
    firsts = []
    for _ in range(3):
        scene = many_materials_scene()
        start = time.perf_counter()
        report = sync.sync_scene(scene)
        firsts.append(time.perf_counter() - start)
    first = statistics.median(firsts)
    noop = []
    for _ in range(20):
        start = time.perf_counter()
        again = sync.sync_scene(scene)
        noop.append(time.perf_counter() - start)
        assert not again.changed
    out["sync"] = {"materials": 100, "lights": 8, "rebuilt": report.rebuilt, "first_sync_seconds": first,
                   "noop_resync_seconds": statistics.median(noop)}
    # a navigation step
    steps = []
    for _ in range(200):
        start = time.perf_counter()
        bpy.ops.fixed_function.navigate_step(mode="FLY", rotate=(0.0, 0.01, 0.0), translate=(0.0, 0.0, -0.01))
        steps.append(time.perf_counter() - start)
    out["navigation_step_seconds"] = statistics.median(steps)
    assert report.rebuilt == 100, report
    print(f"  oracle {out['oracle']['pixel_lights_per_second']:.3g} pixel-lights/s; sync 100x8 {first:.3f} s; "
          f"no-op re-sync {out['sync']['noop_resync_seconds'] * 1e3:.2f} ms; "
          f"navigation step {out['navigation_step_seconds'] * 1e6:.0f} us", flush=True)
    return out


def object_colour_rows(bench: Bench, count: int = 100, lights: int = 8) -> list[dict]:
    """``count`` spheres in ``count`` colours, as ``count`` materials
    against one material whose diffuse follows the object's colour
    (GL_COLOR_MATERIAL): first sync and render time of each (the render
    median of the repeats, the first render, which compiles, apart)."""
    from bl_ext.user_default.fixed_function.addon import sync
    from devtools import scenes
    rows = []
    for shared in (False, True):
        scene = harness.new_scene()
        scene.fixed_function.cull_threshold = 0.0
        scenes.add_camera(scene, location=(0.0, -40.0, 0.0), lens=50)
        rng = np.random.default_rng(7)
        one = scenes.ff_material("Shared", specular=(0.5, 0.5, 0.5), shininess=16.0,
                                 color_material="AMBIENT_AND_DIFFUSE", color_source="OBJECT") if shared else None
        for i in range(count):
            colour = tuple(rng.uniform(0.1, 1.0, 3))
            mat = one or scenes.ff_material(f"M{i:03d}", specular=(0.5, 0.5, 0.5), shininess=16.0,
                                            ambient=colour, diffuse=colour)
            obj = scenes.add_sphere(scene, mat, location=((i % 10) * 2.5 - 11.25, 0.0, (i // 10) * 2.5 - 11.25),
                                    segments=16, rings=8, name=f"S{i:03d}")
            obj.color = colour + (1.0,)
        for i in range(lights):
            scenes.add_light(scene, ("POINT", "SPOT", "SUN")[i % 3], location=(i * 3.0 - 10.0, -8.0, 6.0),
                             name=f"L{i}", quadratic_attenuation=0.01)
        harness.configure_exact_render(scene, 256, 256)
        start = time.perf_counter()  # every material was built before the lights came: all rebuilt
        report = sync.sync_scene(scene)
        sync_seconds = time.perf_counter() - start
        first = bench._render(scene)[1]
        renders = [bench._render(scene)[1] for _ in range(bench.repeats)]
        row = {"label": "1 material, object colour" if shared else f"{count} materials", "objects": count,
               "lights": lights, "materials": 1 if shared else count, "rebuilt": report.rebuilt,
               "sync_seconds": sync_seconds, "first_render_seconds": first,
               "render_seconds": statistics.median(renders)}
        print(f"  colours      {row['label']:28s} sync {sync_seconds:.3f} s ({report.rebuilt} built), first render "
              f"{first:.2f} s, render {row['render_seconds']:.3f} s", flush=True)
        rows.append(row)
    return rows


def edit_rows(bench: Bench, count: int = 100, edits: int = 7) -> list[dict]:
    """One colour edit (the material panel's diffuse, whose update syncs) on
    a material shared by ``count`` linked duplicates of the startup Cube,
    lit per pixel and per vertex (SMOOTH): the median edit, and the
    evaluation it leaves for the next redraw or render (the per-vertex
    modifiers run again)."""
    bpy = bench.bpy
    rows = []
    for model in ("PIXEL", "SMOOTH"):
        bpy.ops.wm.read_homefile()
        scene = bpy.context.scene
        cube = bpy.data.objects["Cube"]
        material = bpy.data.materials["Material"]
        material.fixed_function.shade_model = model
        material.fixed_function.enabled = True
        for i in range(count - 1):
            duplicate = cube.copy()  # a linked duplicate: the same mesh
            duplicate.location = ((i % 10) * 2.5 - 11.0, (i // 10) * 2.5, 0.0)
            scene.collection.objects.link(duplicate)
        bpy.ops.fixed_function.sync()
        layer = bpy.context.view_layer
        times, evaluations = [], []
        for k in range(edits):
            layer.update()
            start = time.perf_counter()
            material.fixed_function.diffuse = (0.2 + 0.1 * k, 0.5, 0.3)
            times.append(time.perf_counter() - start)
            start = time.perf_counter()
            layer.update()
            evaluations.append(time.perf_counter() - start)
        groups = {o.modifiers[-1].node_group.name for o in scene.objects if o.type == "MESH" and o.modifiers}
        rows.append({"label": f"edit one colour: {model}, shared by {count} objects", "shade_model": model,
                     "objects": count, "edit_seconds": statistics.median(times),
                     "evaluate_seconds": statistics.median(evaluations), "modifier_groups": len(groups)})
        print(f"  edit         {model:6s} {count} objects: edit {rows[-1]['edit_seconds'] * 1e3:.2f} ms, then "
              f"evaluation {rows[-1]['evaluate_seconds'] * 1e3:.2f} ms ({len(groups)} modifier groups)", flush=True)
    return rows


# ------------------------------------------------------------------- plot
COLOURS = {"lights": (0.9, 0.4, 0.1), "samples": (0.2, 0.6, 1.0), "resolution": (0.3, 0.8, 0.3),
           "model": (0.9, 0.8, 0.2), "specialize": (0.8, 0.3, 0.8), "engine": (1.0, 1.0, 1.0),
           "animation": (0.2, 0.9, 0.9), "backend": (1.0, 0.5, 0.7),
           "culling": (0.6, 0.6, 0.6)}


def plot(rows: list[dict], path: Path, width: int = 900, height: int = 560) -> None:
    """Scatter of time ratio (x, linear) against max error (y, log10)."""
    import OpenImageIO as oiio
    pts = [r for r in rows if r["group"] in COLOURS and r["max_error"] > 0]
    image = np.full((height, width, 3), 0.08, np.float32)
    left, right, top, bottom = 90, width - 200, 30, height - 60
    xs = [r["ratio"] for r in pts]
    x0, x1 = 0.0, max(2.0, max(xs) * 1.1)
    ey = np.log10([r["max_error"] for r in pts])
    y0, y1 = math.floor(ey.min()), math.ceil(ey.max())
    if y0 == y1:
        y1 += 1
    def to_px(x, e):
        return left + (x - x0) / (x1 - x0) * (right - left), bottom - (e - y0) / (y1 - y0) * (bottom - top)

    image[top:bottom, left] = image[bottom, left:right] = 0.7
    buf = oiio.ImageBuf(image)
    for r, e in zip(pts, ey):
        px, py = to_px(r["ratio"], e)
        oiio.ImageBufAlgo.render_box(buf, int(px) - 4, int(py) - 4, int(px) + 4, int(py) + 4, COLOURS[r["group"]], True)
    def text(x, y, s, size=15, colour=(0.85, 0.85, 0.85)):
        oiio.ImageBufAlgo.render_text(buf, int(x), int(y), s, size, "", colour)

    for e in range(y0, y1 + 1):
        _, py = to_px(x0, e)
        text(20, py + 5, f"1e{e}")
    for tick in np.arange(0.0, x1 + 1e-9, 0.5 if x1 <= 4 else 1.0):
        px, _ = to_px(tick, y0)
        text(px - 10, bottom + 22, f"{tick:g}")
    text(left + 150, height - 12, "render time / floor (median)")
    text(10, 20, "max error vs 8x8 oracle")
    for i, (group, colour) in enumerate(COLOURS.items()):
        y = top + 20 + i * 26
        oiio.ImageBufAlgo.render_box(buf, right + 30, y - 10, right + 40, y, colour, True)
        text(right + 50, top + 20 + i * 26, group if group != "culling" else "culling*", 15, colour)
    text(right + 20, top + 20 + len(COLOURS) * 26 + 20, "dotted: 1.5x target", 14)
    text(right + 20, top + 20 + len(COLOURS) * 26 + 44, "*error at the render's", 13)
    text(right + 20, top + 20 + len(COLOURS) * 26 + 62, " own shading points", 13)
    px, _ = to_px(1.5, y0)
    buf_pixels = buf.get_pixels(oiio.FLOAT)
    buf_pixels[top:bottom:4, int(px)] = (0.9, 0.2, 0.2)
    buf = oiio.ImageBuf(buf_pixels)
    buf.write(str(path), "uint8")


def markdown(results: dict) -> str:
    lines = ["| group | configuration | ratio to floor | max error | RMS error |", "| --- | --- | --- | --- | --- |"]
    for r in results["renders"]:
        lines.append(f"| {r['group']} | {r['label']} | {r['ratio']:.3f} | {r['max_error']:.2e} "
                     f"| {r['rms_error']:.2e} |")
    lines += ["", "| culling threshold | lights kept of 64 | ratio to floor | max error (every pixel) |",
              "| --- | --- | --- | --- |"]
    for r in results["culling"]:
        lines.append(f"| {r['threshold']:.5f} | {r['lights_kept']} | {r['ratio']:.3f} | {r['max_error']:.2e} |")
    lines += ["", "| backend | lights | resolution | seconds | ratio to its floor | ratio to the SVM floor "
                  "| first render extra s | 16x16 render s | first sync s |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in results.get("backends", []):
        lines.append(f"| {r['backend']} | {r['lights']} | {r['resolution']} | {r['seconds']:.4f} | {r['ratio']:.3f} "
                     f"| {r['ratio_svm_floor']:.3f} | {r['compile_seconds']:.3f} | {r['start_seconds']:.3f} "
                     f"| {r['sync_seconds']:.3f} |")
    lines += ["", "| emission sampling (8 lights, 128 x 128, a 131,072-triangle sphere) | seconds | ratio to floor |",
              "| --- | --- | --- |"]
    for r in results.get("emission_sampling", []):
        lines.append(f"| {r['mode']} | {r['seconds']:.4f} | {r['ratio']:.3f} |")
    lines += ["", "| baseline | ratio to floor | noise (RMS vs 1024 spp) |", "| --- | --- | --- |"]
    for r in results["principled"]:
        lines.append(f"| {r['label']} | {r['ratio']:.2f} | {r['noise_rms']:.2e} |")
    if results.get("object_colour"):
        lines += ["", "| 100 spheres in 100 colours, 8 lights, 256x256 | materials | first sync | first render "
                      "(compiles) | render |", "| --- | --- | --- | --- | --- |"]
        for r in results["object_colour"]:
            lines.append(f"| {r['label']} | {r['materials']} | {r['sync_seconds']:.3f} s | "
                         f"{r['first_render_seconds']:.2f} s | {r['render_seconds']:.3f} s |")
    if results.get("edits"):
        lines += ["", "| edit one colour, a material shared by 100 linked duplicates | edit | then evaluation | "
                      "modifier groups |", "| --- | --- | --- | --- |"]
        for r in results["edits"]:
            lines.append(f"| {r['shade_model']} | {r['edit_seconds'] * 1e3:.2f} ms "
                         f"| {r['evaluate_seconds'] * 1e3:.2f} ms | {r['modifier_groups']} |")
        pixel, smooth = (next(r for r in results["edits"] if r["shade_model"] == m) for m in ("PIXEL", "SMOOTH"))
        lines.append(f"\nSMOOTH edit: {smooth['edit_seconds'] / pixel['edit_seconds']:.1f} x the PIXEL edit "
                     "(target <= 2)")
    t = results["timings"]
    lines += ["", f"- oracle: {t['oracle']['pixel_lights_per_second']:.3g} pixel-lights per second "
                  f"(ray cast {t['oracle']['ray_cast_seconds']:.3f} s, shade {t['oracle']['shade_seconds']:.3f} s, "
                  "128x128, 8 lights)",
              f"- sync of 100 materials x 8 lights: {t['sync']['first_sync_seconds']:.3f} s (target < 1 s)",
              f"- no-op re-sync: {t['sync']['noop_resync_seconds'] * 1e3:.2f} ms (target < 10 ms)",
              f"- navigation step: {t['navigation_step_seconds'] * 1e6:.0f} us"]
    eight = next(r for r in results["renders"] if r["group"] == "lights" and r["lights"] == 8)
    lines.append(f"- 8 lights at 1 spp (SVM, 128 x 128): {eight['ratio']:.3f} x the floor")
    for r in results.get("backends", []):
        if r["resolution"] == 512 and r["lights"] in (8, 64):
            target = {("OSL", 8): 1.5, ("OSL", 64): 3.0, ("SVM", 8): 3.0}.get((r["backend"], r["lights"]))
            if target:
                lines.append(f"- {r['backend']} {r['lights']} lights at 512x512: {r['ratio']:.3f} x its floor "
                             f"(target <= {target:g}), {r['ratio_svm_floor']:.3f} x the SVM floor")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--quick", action="store_true", help="fewer configurations and repeats")
    parser.add_argument("--no-eevee", action="store_true", help="skip EEVEE (slow shader compile here)")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    parser.add_argument("--only-principled", action="store_true",
                        help="re-measure the Principled baseline alone and update results.json")
    parser.add_argument("--only-colour", action="store_true",
                        help="re-measure the object-colour rows alone and update results.json")
    parser.add_argument("--only-backends", action="store_true",
                        help="re-measure SVM against OSL alone and update results.json")
    parser.add_argument("--only-timings", action="store_true",
                        help="re-measure the oracle, the sync of 100 materials x 8 lights, the no-op re-sync and a "
                             "navigation step alone and update results.json")
    parser.add_argument("--only-edits", action="store_true",
                        help="re-measure the colour edit (PIXEL against SMOOTH, 100 objects) alone and update "
                             "results.json")
    args = parser.parse_args(argv)
    repeats = 3 if args.quick else args.repeats
    workdir = Path(tempfile.mkdtemp(prefix="ff-bench-"))
    harness.load_extension(workdir)
    bench = Bench(repeats, workdir)
    if args.only_principled or args.only_colour or args.only_edits or args.only_timings:
        results = json.loads((args.out / "results.json").read_text())
        if args.only_timings:
            results["timings"] = timing_rows(bench)
        if args.only_principled:
            results["principled"] = principled_rows(bench, (1, 16, 64, 256))
        if args.only_colour:
            results["object_colour"] = object_colour_rows(bench)
        if args.only_edits:
            results["edits"] = edit_rows(bench)
        (args.out / "results.json").write_text(json.dumps(results, indent=2, default=float))
        (args.out / "results.md").write_text(markdown(results))
        print(markdown(results))
        return 0
    if args.only_backends:
        results = json.loads((args.out / "results.json").read_text())
        results["backends"] = backend_rows(bench)
        (args.out / "results.json").write_text(json.dumps(results, indent=2, default=float))
        (args.out / "results.md").write_text(markdown(results))
        plot(results["renders"] + culling_with_errors(results["culling"]) +
             [r for r in results["backends"] if "max_error" in r], args.out / "plot.png")
        print(markdown(results))
        return 0
    renders = []
    light_counts = (1, 8, 64) if args.quick else (1, 2, 4, 8, 16, 64)
    print("sweeps (median of %d, interleaved with the floor):" % repeats, flush=True)
    for n in light_counts:
        renders.append(bench.measure(f"{n} lights", "lights", ("lights", n, 128), lights=n))
    for spp in ((1, 4, 16) if args.quick else (1, 4, 16, 64)):
        renders.append(bench.measure(f"{spp} spp", "samples", ("lights", 8, 128), lights=8, spp=spp))
    for res in ((64, 128) if args.quick else (64, 128, 256)):
        renders.append(bench.measure(f"{res}x{res}", "resolution", ("lights", 8, res), lights=8, resolution=res))
    for model in ("LAMBERT", "PHONG", "BLINN_PHONG"):
        renders.append(bench.measure(model, "model", ("model", model), lights=8, model=model))
    for specialize in (True, False):  # a matte material: the everything-on tree still runs specular
        label = "specialized (matte)" if specialize else "everything on (matte)"
        renders.append(bench.measure(label, "specialize", ("matte", 8, 128), lights=8, specular=0.0,
                                     specialize=specialize))
    for animated in (False, True):  # constants Cycles can fold, against values driven every frame
        label = "animated (driven)" if animated else "still (constants)"
        renders.append(bench.measure(label, "animation", ("lights", 8, 128), lights=8, animated=animated))
    if not args.no_eevee:
        renders.append(bench.measure("EEVEE", "engine", ("lights", 8, 128), lights=8, engine="EEVEE"))
    from bl_ext.user_default.fixed_function.core.culling import DEFAULT_THRESHOLD as DEFAULT_CULL_THRESHOLD
    culling = culling_rows(bench, (0.0, DEFAULT_CULL_THRESHOLD, 1 / 1024, 1 / 512, 1 / 128) if not args.quick
                           else (0.0, DEFAULT_CULL_THRESHOLD))
    emission = emission_sampling_rows(bench)
    backends = backend_rows(bench, ((8, 128), (8, 512), (64, 512)) if args.quick else
                            ((1, 128), (8, 128), (64, 128), (1, 512), (8, 512), (64, 512)))
    principled = principled_rows(bench, (1, 16) if args.quick else (1, 16, 64, 256))
    timings = timing_rows(bench)
    object_colour = object_colour_rows(bench)
    edits = edit_rows(bench)
    import shade_models
    print("shade models (PIXEL, SMOOTH, FLAT):", flush=True)
    shade = shade_models.rows(bench, args.quick)
    results = {"repeats": repeats, "reference_grid": REFERENCE_GRID, "renders": renders, "culling": culling,
               "backends": backends, "emission_sampling": emission, "principled": principled, "timings": timings,
               "object_colour": object_colour, "edits": edits}
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps(results, indent=2, default=float))
    (args.out / "results.md").write_text(markdown(results))
    plot(renders + culling_with_errors(culling) + [r for r in backends if "max_error" in r], args.out / "plot.png")
    shade_models.write(shade, args.out)  # shade_models.json, .md and .png
    print(markdown(results))
    return 0


def culling_with_errors(rows):
    return [dict(r, rms_error=0.0) for r in rows if r["max_error"] > 0]


if __name__ == "__main__":
    sys.exit(main())

"""Benchmark: the Fixed Function engine against the node path's renderers and
Mesa's own fixed-function pipeline, side by side in one run.

    python bench/engine.py [--resolutions 512x512,1920x1080] [--lights 1,8,64]
                           [--triangles 2k,131k,1M]
                           [--renderers engine,fixed,mesa,floor,svm,osl,eevee]
                           [--repeats 3] [--frames 6] [--out bench]

For each configuration (a UV sphere of about 2k, 131k or 1M triangles,
Blinn-Phong, lit by 1, 8 or 64 attenuated point lights, at each
resolution), these are measured side by side, interleaved: ``--repeats``
rounds, in each of which every one of them draws ``--frames`` frames, the
order turned by one each round, so that the machine's load weighs on all
alike; each is the median of all its frames, with their spread:

* the engine per vertex (SMOOTH, what GL drew) and per pixel (PIXEL, the
  node path's image): each frame of an animation (a light moves: no sync,
  no mesh read), with where the frame's time goes: reading the scene,
  preparing, submitting the draw, reading the image back (which waits for
  the rasteriser), and handing the result to Blender; and the first frame
  from nothing (compiles, uploads), once;
* *fixed*: an engine that draws nothing and hands Blender a float image of
  the size as the engine does: Blender's own per-frame cost (the frame
  change, the result, writing the file), which the engine's frame holds;
* Mesa's fixed-function pipeline (OSMesa): a GL program's frame, its state
  set, ``glDrawElements`` with the same indexed vertices, the float image
  read back (GL has 8 lights: none for 64);
* the Cycles constant-Emission floor (emission sampling off): its
  animation frame, and its F12.

Then, one after the other (not side by side), F12 of Cycles with the
generated trees (SVM and OSL), and of EEVEE with them (the first frame,
with its shader compile, then steady) and with its constant-Emission
floor.

Rows measured replace those of the same configuration in ``engine.json``,
so a subset can be measured again; ``engine.md`` and ``engine.png`` are
written from all rows.  Not a test: timings on a shared machine are noisy.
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
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402

#: (segments, rings) of the UV sphere: 2 segments (rings - 1) triangles.
TRIANGLES = {"2k": (32, 33), "131k": (256, 257), "1M": (724, 725)}
RENDERERS = ("engine", "fixed", "mesa", "floor", "svm", "osl", "eevee")
TARGET = ("1920x1080", 8, "131k")


def build(tessellation: tuple[int, int], lights: int, width: int, height: int):
    """The benchmark scene, synced for the node path (PIXEL trees)."""
    import bpy
    from devtools import scenes
    scene = harness.new_scene()
    scene.fixed_function.cull_threshold = 0.0
    scenes.add_camera(scene, location=(0.0, -4.2, 0.8), target=(0.0, 0.0, 0.0), lens=40)
    from timing import ring_lit_sphere
    material = ring_lit_sphere(scene, tessellation, lights).active_material
    harness.configure_exact_render(scene, width, height)
    scene.render.use_persistent_data = True  # Cycles keeps its BVH between frames: its best case
    for layer in scene.view_layers:
        layer.use_pass_z = False
    bpy.ops.fixed_function.sync()
    return scene, material


def _render_seconds(scene) -> float:
    import bpy
    start = time.perf_counter()
    bpy.ops.render.render(write_still=False, scene=scene.name)
    return time.perf_counter() - start


def first_and_steady(scene, repeats: int) -> dict:
    """The first render (compiles, builds) and the median of the next,
    with their spread."""
    first = _render_seconds(scene)
    return {"first_seconds": first, **spread([_render_seconds(scene) for _ in range(repeats)])}


def spread(values) -> dict:
    """The median of ``values`` and their spread: least, greatest, the
    quartiles, how many."""
    values = sorted(float(v) for v in values)
    q1, q3 = np.percentile(values, [25, 75])
    return {"seconds": statistics.median(values), "min": values[0], "max": values[-1], "q1": float(q1),
            "q3": float(q3), "count": len(values)}


def animate(scene, frames: int, workdir: Path) -> tuple[np.ndarray, list[dict]]:
    """Render an animation of ``frames`` + 1 frames in which a light moves
    (no sync, no mesh changes): each frame's seconds from its start to the
    next one's (Blender's frame change, the render, the result, the file),
    the first left out, and the engine's report of each frame."""
    import bpy
    from bl_ext.user_default.fixed_function.addon.engine import report
    light = bpy.data.objects["L00"]
    if light.animation_data is None:
        for frame in (1, frames + 1):
            light.location.z = 2.0 + 0.05 * frame
            light.keyframe_insert("location", frame=frame)
    scene.frame_start, scene.frame_end = 1, frames + 1
    settings = scene.render.image_settings
    settings.media_type, settings.file_format = "IMAGE", "BMP"  # writing the frame: as little as Blender allows
    scene.render.filepath = str(workdir / "frame_")
    starts, inside = [], []
    pre = lambda *_a: starts.append(time.perf_counter())  # noqa: E731
    post = lambda *_a: inside.append(dict(report.last_report.timings))  # noqa: E731
    bpy.app.handlers.render_pre.append(pre)
    bpy.app.handlers.render_post.append(post)
    try:
        bpy.ops.render.render(animation=True, scene=scene.name)
        starts.append(time.perf_counter())
    finally:
        bpy.app.handlers.render_pre.remove(pre)
        bpy.app.handlers.render_post.remove(post)
    scene.frame_set(1)
    return np.diff(starts)[1:], inside[1:]  # the animation's first frame compares its meshes: left out


_fixed_pixels: dict = {}


def fixed_cost_engine() -> str:
    """A render engine that draws nothing and hands Blender a ready float
    image of the render's size as the engine does (``begin_result``, the
    Combined pass's ``foreach_set``, ``end_result``), in a GPU context as
    the engine's: its animation frame is what Blender's handling of a frame
    costs any such engine (the frame change, the result, writing the file).
    Its idname, registered once."""
    import bpy
    name = "FF_BENCH_FIXED_COST"
    if getattr(bpy.types, name, None) is not None:
        return name

    class FixedCost(bpy.types.RenderEngine):
        bl_idname = name
        bl_label = "Fixed per-frame cost"
        bl_use_gpu_context = True
        bl_use_postprocess = True

        def render(self, depsgraph):
            render = depsgraph.scene.render
            scale = render.resolution_percentage / 100.0
            width, height = int(render.resolution_x * scale), int(render.resolution_y * scale)
            if (width, height) not in _fixed_pixels:
                _fixed_pixels[(width, height)] = np.full(width * height * 4, 0.5, np.float32)
            result = self.begin_result(0, 0, width, height, layer=depsgraph.view_layer.name)
            result.layers[0].passes["Combined"].rect.foreach_set(_fixed_pixels[(width, height)])
            self.end_result(result)

    FixedCost.__name__ = name
    bpy.utils.register_class(FixedCost)
    return name


def mesa_drawer(scene):
    """One frame of Mesa's fixed-function pipeline drawing the sphere's
    indexed vertices (the SMOOTH stream the engine uploads) with the same
    state, as a function returning its seconds (None: no Mesa here, or more
    lights than GL has)."""
    import bpy
    from bl_ext.user_default.fixed_function.addon import scene_state
    from bl_ext.user_default.fixed_function.addon.engine.meshes import read_mesh
    from bl_ext.user_default.fixed_function.core.streams import stream
    from devtools import mesa_pipeline, oracle_adapter
    if mesa_pipeline.available() is not None:
        return None
    layer = scene.view_layers[0]
    context = scene_state.gather(scene, layer)
    lights = [scene_state.light_params(src, name) for name, src in context.lights.items()]
    if len(lights) > mesa_pipeline.MAX_LIGHTS:
        return None
    sphere = next(o for o in scene.objects if o.type == "MESH")
    mesh = sphere.evaluated_get(bpy.context.evaluated_depsgraph_get()).data
    data = stream(read_mesh(mesh), "SMOOTH", 1)
    camera = oracle_adapter.camera_from_scene(scene)
    material = scene_state.material_params(bpy.data.materials["Bench"])
    state = mesa_pipeline.MesaScene([], [material], ["SMOOTH"], lights, scene_state.scene_params(scene),
                                    np.asarray(camera.matrix, float), np.asarray(camera.frame, float),
                                    camera.orthographic, scene.camera.data.clip_start, scene.camera.data.clip_end,
                                    camera.width, camera.height)
    context_gl = mesa_pipeline.context(camera.width, camera.height)
    draw = lambda: mesa_pipeline.draw_arrays(context_gl, state, data.attributes["ff_position"],  # noqa: E731
                                             data.attributes["ff_normal"], data.indices, material)
    draw.first_seconds = draw()
    draw.gl = {"gl_vertices": data.vertex_count, "gl_triangles": len(data.indices)}
    return draw


def floor_material():
    import bpy
    floor = bpy.data.materials.get("Floor") or bpy.data.materials.new("Floor")
    tree = floor.node_tree
    tree.nodes.clear()
    emission = tree.nodes.new("ShaderNodeEmission")
    emission.inputs["Color"].default_value = (0.5, 0.5, 0.5, 1.0)
    tree.links.new(emission.outputs[0], tree.nodes.new("ShaderNodeOutputMaterial").inputs["Surface"])
    floor.cycles.emission_sampling = "NONE"
    return floor


#: The renderers measured side by side, frame for frame, in each round.
INTERLEAVED = ("engine SMOOTH", "engine PIXEL", "fixed", "mesa", "cycles floor")


def interleaved(scene, material, renderers, repeats: int, frames: int, workdir: Path) -> dict[str, dict]:
    """The engine (per vertex and per pixel), the fixed per-frame cost,
    Mesa and the Cycles floor measured in ``repeats`` rounds, each round
    every renderer's ``frames`` animation frames (Mesa: frames drawn), the
    order turned by one each round, so that what the machine's load does
    to one it does to all: each renderer's frames of every round, with
    their spread, and the engine's first frame and parts."""
    from bl_ext.user_default.fixed_function.addon.engine import final, report
    sphere = next(o for o in scene.objects if o.type == "MESH")
    floor = floor_material()
    results: dict[str, dict] = {}
    runs = {}

    def engine_run(shade_model):
        def run():
            sphere.material_slots[0].material = material
            material.fixed_function.shade_model = shade_model
            scene.render.engine = "FIXED_FUNCTION"
            return animate(scene, frames, workdir)
        return run

    if "engine" in renderers:
        for shade_model in ("SMOOTH", "PIXEL"):
            runs[f"engine {shade_model}"] = engine_run(shade_model)
            material.fixed_function.shade_model = shade_model
            scene.render.engine = "FIXED_FUNCTION"
            final.reset()
            first = _render_seconds(scene)  # from nothing: reading, uploading, compiling
            compiled = list(report.last_report.compiled)
            results[f"engine {shade_model}"] = {"first_seconds": first,
                                                "compile_seconds": [seconds for _name, seconds in compiled],
                                                "programs": [name for name, _seconds in compiled]}
        material.fixed_function.shade_model = "PIXEL"
    if "fixed" in renderers:
        engine = fixed_cost_engine()

        def fixed_run():
            scene.render.engine = engine
            return animate(scene, frames, workdir)
        runs["fixed"] = fixed_run
        results["fixed"] = {}
    if "mesa" in renderers:
        draw = mesa_drawer(scene)
        if draw is not None:
            runs["mesa"] = lambda: ([draw() for _ in range(frames)], None)
            results["mesa"] = {"first_seconds": draw.first_seconds, **draw.gl}
    if "floor" in renderers:
        def floor_run():
            sphere.material_slots[0].material = floor
            scene.render.engine = "CYCLES"
            return animate(scene, frames, workdir)
        runs["cycles floor"] = floor_run
        sphere.material_slots[0].material = floor
        scene.render.engine = "CYCLES"
        results["cycles floor"] = {"f12_seconds": first_and_steady(scene, repeats)["seconds"]}
    walls: dict[str, list] = {name: [] for name in runs}
    inside: dict[str, list] = {name: [] for name in runs}
    order = list(runs)
    for round_ in range(repeats):
        turn = round_ % len(order)
        for name in order[turn:] + order[:turn]:
            seconds, timings = runs[name]()
            walls[name] += list(seconds)
            inside[name] += timings or []
    sphere.material_slots[0].material = material
    for name in runs:
        results[name].update(spread(walls[name]))
        if name.startswith("engine"):
            steady = inside[name]
            parts = {part: statistics.median(t.get(part, 0.0) for t in steady)
                     for part in ("scene", "prepare", "draw", "read_back", "result", "total")}
            own = [t.get("total", 0.0) - t.get("result", 0.0) for t in steady]
            results[name].update(engine_seconds=parts["total"], parts=parts, own=spread(own),
                                 mesh_reads=sum(t.get("mesh_reads", 0) for t in steady))
    return results


def measure(resolution: str, lights: int, triangles: str, renderers, repeats: int, frames: int,
            workdir: Path) -> list[dict]:
    import bpy
    width, height = (int(v) for v in resolution.split("x"))
    scene, material = build(TRIANGLES[triangles], lights, width, height)
    base = {"resolution": resolution, "lights": lights, "triangles": triangles}
    rows = []

    def row(renderer, result):
        if result is None:
            return
        rows.append({"renderer": renderer, **base, **result})
        extra = f" ({result['min']:.3f} to {result['max']:.3f}, {result['count']})" if "min" in result else ""
        print(f"  {resolution:>9s} {lights:3d} lights {triangles:>4s}  {renderer:14s} {result['seconds']:8.3f} s"
              f"{extra}", flush=True)

    for renderer, result in interleaved(scene, material, renderers, repeats, frames, workdir).items():
        row(renderer, result)
    scene.render.engine = "CYCLES"
    bpy.ops.fixed_function.sync()
    if "svm" in renderers:
        scene.cycles.shading_system = False
        bpy.ops.fixed_function.sync()
        row("cycles svm", first_and_steady(scene, repeats))
    if "osl" in renderers:
        scene.cycles.shading_system = True
        bpy.ops.fixed_function.sync()
        row("cycles osl", first_and_steady(scene, repeats))
        scene.cycles.shading_system = False
        bpy.ops.fixed_function.sync()
    if "eevee" in renderers:
        scene.render.engine = "BLENDER_EEVEE"
        row("eevee", first_and_steady(scene, repeats))
        sphere = next(o for o in scene.objects if o.type == "MESH")
        sphere.material_slots[0].material = floor_material()
        scene.render.engine = "BLENDER_EEVEE"
        row("eevee floor", first_and_steady(scene, repeats))
    return rows


# --------------------------------------------------------------------------
# Writing


def _key(row: dict) -> tuple:
    return (row["renderer"], row["resolution"], row["lights"], row["triangles"])


def _order(row: dict) -> tuple:
    return (row["resolution"] != "512x512", list(TRIANGLES).index(row["triangles"]), row["lights"])


COLUMNS = ("engine SMOOTH", "engine PIXEL", "fixed", "mesa", "cycles floor")
#: The node path's renderers, F12, measured after the others.
F12_COLUMNS = ("cycles svm", "cycles osl", "eevee", "eevee floor")


def _spread_cell(r: dict) -> str:
    return f"{r['seconds']:.3f} ({r['min']:.3f}-{r['max']:.3f})" if "min" in r else f"{r['seconds']:.3f}"


def _own(r: dict) -> dict:
    """The engine's own part of a frame (its render call less the result
    handed to Blender), with its spread."""
    return r.get("own") or {"seconds": r["engine_seconds"] - r["parts"]["result"]}


def _grid(by: dict, configs: list, columns: tuple, first: str = "") -> list[str]:
    lines = [f"| {first}resolution | lights | triangles | " + " | ".join(columns) + " |",
             "| --- | --- | --- | " + " | ".join("---" for _ in columns) + " |"]
    for resolution, lights, triangles in configs:
        cells = []
        for column in columns:
            r = by.get((column, resolution, lights, triangles))
            if r is None:
                cells.append("n/a" if column == "mesa" and lights > 8 else "")
            elif column == "eevee":
                cells.append(f"{_spread_cell(r)} ({r['first_seconds']:.2f})")
            else:
                cells.append(_spread_cell(r))
        lines.append(f"| {resolution} | {lights} | {triangles} | " + " | ".join(cells) + " |")
    return lines


def markdown(rows: list[dict]) -> str:
    by = {_key(r): r for r in rows}
    configs = sorted({(r["resolution"], r["lights"], r["triangles"]) for r in rows},
                     key=lambda c: _order({"resolution": c[0], "lights": c[1], "triangles": c[2]}))
    lines = ["Frame seconds: the median, the least and the greatest in brackets.  Measured side by side: in each "
             "round every one of them drew its frames (an animation frame: frame change, render, result, writing "
             "the file; Mesa: its frame), the order turned each round.  *fixed*: an engine that draws nothing and "
             "hands Blender a float image of the size as the engine does, its animation frame (Blender's "
             "per-frame cost).", "", *_grid(by, configs, COLUMNS)]
    lines += ["", "Where an engine frame's time goes (medians of the animation's frames, seconds; the first frame "
              "from nothing: reading, uploading, compiling):", "",
              "| resolution | lights | triangles | shade model | frame | first frame | scene | prepare | "
              "draw (submit) | read-back (waits for the rasteriser) | result (Blender) | rest (frame change, file) "
              "| programs, compile ms |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for resolution, lights, triangles in configs:
        for shade in ("SMOOTH", "PIXEL"):
            r = by.get((f"engine {shade}", resolution, lights, triangles))
            if r is None:
                continue
            p = r["parts"]
            compile_ms = ", ".join(f"{1e3 * s:.0f}" for s in r["compile_seconds"])
            lines.append(f"| {resolution} | {lights} | {triangles} | {shade} | {r['seconds']:.3f} | "
                         f"{r['first_seconds']:.3f} | {p['scene']:.3f} | {p['prepare']:.3f} | {p['draw']:.3f} | "
                         f"{p['read_back']:.3f} | {p['result']:.3f} | {r['seconds'] - p['total']:.3f} | "
                         f"{len(r['compile_seconds'])}: {compile_ms} |")
    lines += ["", "The engine against Mesa, row by row (seconds, medians; *own*: the engine's render call less "
              "handing the result to Blender, which the fixed cost holds; *frame - fixed*: the same measured from "
              "outside):", "",
              "| against Mesa: resolution | lights | triangles | Mesa | fixed | SMOOTH frame | SMOOTH frame - fixed "
              "| SMOOTH own | SMOOTH own / Mesa | PIXEL own | PIXEL own / Mesa |",
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |"]
    for resolution, lights, triangles in configs:
        mesa = by.get(("mesa", resolution, lights, triangles))
        fixed = by.get(("fixed", resolution, lights, triangles))
        smooth = by.get(("engine SMOOTH", resolution, lights, triangles))
        pixel = by.get(("engine PIXEL", resolution, lights, triangles))
        if mesa is None or smooth is None or pixel is None:
            continue
        own_smooth, own_pixel = _own(smooth), _own(pixel)
        beyond = f"{smooth['seconds'] - fixed['seconds']:.3f}" if fixed is not None else ""
        lines.append(f"| {resolution} | {lights} | {triangles} | {_spread_cell(mesa)} | "
                     f"{_spread_cell(fixed) if fixed is not None else ''} | {_spread_cell(smooth)} | {beyond} | "
                     f"{_spread_cell(own_smooth)} | {own_smooth['seconds'] / mesa['seconds']:.2f} | "
                     f"{_spread_cell(own_pixel)} | {own_pixel['seconds'] / mesa['seconds']:.2f} |")
    lines += ["", "F12 seconds of the node path's renderers (medians; measured after the others, one after the "
              "other; EEVEE's first frame, with its shader compile, in brackets):", "",
              *_grid(by, configs, F12_COLUMNS, "node path: "), "", *targets(by)]
    return "\n".join(lines) + "\n"


def targets(by: dict) -> list[str]:
    resolution, lights, triangles = TARGET
    engine = by.get(("engine SMOOTH", resolution, lights, triangles))
    lines = [f"Targets at {resolution}, {lights} lights, {triangles} triangles:"]
    if engine is None:
        return lines + ["- not measured in these rows"]
    mesa = by.get(("mesa", resolution, lights, triangles))
    fixed = by.get(("fixed", resolution, lights, triangles))
    floor = by.get(("cycles floor", resolution, lights, triangles))
    wide = by.get(("engine SMOOTH", resolution, 64, triangles))
    if mesa is not None:
        own = _own(engine)["seconds"]
        ratio = own / mesa["seconds"]
        fixed_text = f"Blender's fixed per-frame cost {fixed['seconds']:.3f} s (an engine that draws nothing: " \
                     "the result handed over, the frame change, the file) and " if fixed is not None else ""
        lines.append(f"- animation frame {engine['seconds']:.3f} s: {fixed_text}the engine's own part {own:.3f} s "
                     f"against Mesa's frame (its state, the draw, the float read-back) {mesa['seconds']:.3f} s: "
                     f"{ratio:.2f} x (target at most 1.5 x: {'met' if ratio <= 1.5 else 'missed'})")
    ratios = []
    for (renderer, res, count, tris), row in by.items():
        mesa_row = by.get(("mesa", res, count, tris))
        if renderer == "engine SMOOTH" and mesa_row is not None:
            ratios.append(_own(row)["seconds"] / mesa_row["seconds"])
    if ratios:
        lines.append(f"- every row with Mesa ({len(ratios)}): the engine's own part per vertex "
                     f"{min(ratios):.2f} to {max(ratios):.2f} x Mesa's frame (target at most 1.5 x: met in "
                     f"{sum(r <= 1.5 for r in ratios)} of {len(ratios)})")
    if floor is not None:
        speed = floor["seconds"] / engine["seconds"]
        lines.append(f"- {speed:.2f} x faster than the Cycles constant-Emission floor's animation frame "
                     f"({floor['seconds']:.3f} s, emission sampling off; target at least 3 x: "
                     f"{'met' if speed >= 3.0 else 'missed'}); its F12 {floor['f12_seconds']:.3f} s, "
                     f"{floor['f12_seconds'] / engine['seconds']:.2f} x")
    if wide is not None:
        ratio = wide["seconds"] / engine["seconds"]
        lines.append(f"- 64 lights per vertex {wide['seconds']:.3f} s, {ratio:.2f} x the 8-light frame "
                     f"(target at most 2 x: {'met' if ratio <= 2.0 else 'missed'})")
    return lines


PLOT_COLOURS = {"engine SMOOTH": (0.2, 0.9, 0.3), "engine PIXEL": (0.2, 0.6, 1.0), "fixed": (0.5, 0.5, 0.5),
                "mesa": (1.0, 1.0, 1.0),
                "cycles svm": (0.9, 0.4, 0.1), "cycles osl": (0.9, 0.8, 0.2), "cycles floor": (0.6, 0.3, 0.1),
                "eevee": (0.8, 0.3, 0.8), "eevee floor": (0.5, 0.2, 0.5)}


def plot(rows: list[dict], path: Path, width: int = 1100, height: int = 520) -> None:
    """Frame seconds (log) per configuration, one panel per resolution, one
    colour per renderer (OpenImageIO draws it: matplotlib is not a
    dependency)."""
    import OpenImageIO as oiio
    image = np.full((height, width, 3), 0.08, np.float32)
    buf = oiio.ImageBuf(image)
    text = lambda x, y, s, size=14, colour=(0.85, 0.85, 0.85): oiio.ImageBufAlgo.render_text(  # noqa: E731
        buf, int(x), int(y), s, size, "", colour)
    seconds = [r["seconds"] for r in rows if r["seconds"] > 0]
    if not seconds:
        buf.write(str(path), "uint8")
        return
    y0, y1 = math.floor(math.log10(min(seconds))), math.ceil(math.log10(max(seconds)))
    y1 = y1 if y1 > y0 else y0 + 1
    top, bottom, legend = 40, height - 70, 170
    panels = sorted({r["resolution"] for r in rows}, key=lambda s: s != "512x512")
    panel_width = (width - legend - 80) // max(len(panels), 1)
    configs = [(t, l) for t in TRIANGLES for l in (1, 8, 64)]
    to_y = lambda s: bottom - (math.log10(s) - y0) / (y1 - y0) * (bottom - top)  # noqa: E731
    for p, resolution in enumerate(panels):
        left = 80 + p * panel_width
        oiio.ImageBufAlgo.render_line(buf, left, bottom, left + panel_width - 20, bottom, (0.6, 0.6, 0.6))
        oiio.ImageBufAlgo.render_line(buf, left, top, left, bottom, (0.6, 0.6, 0.6))
        text(left + 10, top - 12, resolution, 16)
        step = (panel_width - 40) / len(configs)
        for i, (triangles, lights) in enumerate(configs):
            x = left + 20 + (i + 0.5) * step
            text(x - 8, bottom + 18, str(lights), 12)
            if lights == 8:
                text(x - 14, bottom + 36, triangles, 13)
            for k, (renderer, colour) in enumerate(PLOT_COLOURS.items()):
                r = next((r for r in rows if r["renderer"] == renderer and r["resolution"] == resolution
                          and r["lights"] == lights and r["triangles"] == triangles), None)
                if r is not None and r["seconds"] > 0:
                    px, py = int(x - 10 + 20 * k / len(PLOT_COLOURS)), int(to_y(r["seconds"]))
                    oiio.ImageBufAlgo.render_box(buf, px - 3, py - 3, px + 3, py + 3, colour, True)
    for e in range(y0, y1 + 1):
        text(20, to_y(10.0 ** e) + 5, f"1e{e} s", 13)
    for i, (renderer, colour) in enumerate(PLOT_COLOURS.items()):
        y = top + 10 + 24 * i
        oiio.ImageBufAlgo.render_box(buf, width - legend, y - 10, width - legend + 10, y, colour, True)
        text(width - legend + 18, y, renderer, 14, colour)
    text(80, height - 10, "frame seconds per configuration: lights (1, 8, 64) under triangles (2k, 131k, 1M)", 14)
    buf.write(str(path), "uint8")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--resolutions", default="512x512,1920x1080")
    parser.add_argument("--lights", default="1,8,64")
    parser.add_argument("--triangles", default=",".join(TRIANGLES))
    parser.add_argument("--renderers", default=",".join(RENDERERS), help=f"any of {', '.join(RENDERERS)}")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--frames", type=int, default=6, help="animation frames timed for the engine")
    parser.add_argument("--out", type=Path, default=ROOT / "bench" / "results")
    args = parser.parse_args(argv)
    renderers = args.renderers.split(",")
    unknown = set(renderers) - set(RENDERERS) | set(args.triangles.split(",")) - set(TRIANGLES)
    if unknown:
        parser.error(f"unknown {', '.join(sorted(unknown))}")
    workdir = Path(tempfile.mkdtemp(prefix="ff-bench-engine-"))
    harness.load_extension(workdir)
    path = args.out / "engine.json"
    rows = json.loads(path.read_text())["rows"] if path.is_file() else []
    print("frame seconds, medians (engine: animation frames):", flush=True)
    for resolution in args.resolutions.split(","):
        for triangles in args.triangles.split(","):
            for lights in (int(v) for v in args.lights.split(",")):
                measured = measure(resolution, lights, triangles, renderers, args.repeats, args.frames, workdir)
                keys = {_key(r) for r in measured}
                rows = sorted([r for r in rows if _key(r) not in keys] + measured, key=_order)
                args.out.mkdir(parents=True, exist_ok=True)
                path.write_text(json.dumps({"rows": rows}, indent=2))
                (args.out / "engine.md").write_text(markdown(rows))
                plot(rows, args.out / "engine.png")
    print(markdown(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())

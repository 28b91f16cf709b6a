"""F12 and ``bpy.ops.render.render()``: a frame drawn, read back and handed
to Blender as the render result (Combined, and Depth where the view layer
asks for it).

One :class:`Renderer` serves every final render of the session, so its
meshes, textures and programs outlive each render; an animation renders
frame after frame from one depsgraph, which reports exactly what each
frame changed.
"""

from __future__ import annotations

import math
import time

import bpy
import numpy as np

from ...core.projection import region, sample_offsets, shutter_times
from . import report as report_module
from .camera import aperture, camera_view, render_region, render_size
from .draw import NO_DEPTH, Renderer, layers_line
from .report import EngineReport, describe
from .scene import read_frame, updated_ids

_renderer: Renderer | None = None
_stale = False


def renderer() -> Renderer:
    """The session's renderer for final renders (called in the render's GPU
    context: a renderer let go is freed here, where its GPU data lives)."""
    global _renderer, _stale
    if _renderer is None or _stale:
        _renderer, _stale = Renderer(), False
    return _renderer


def release() -> None:
    """Let the session's GPU data go now, while Blender's GPU module is
    there to free it (on unregister, and at exit before Blender shuts
    down: a GPU object collected after that crashes the process)."""
    global _renderer
    _renderer = None


@bpy.app.handlers.persistent
def reset(*_args) -> None:
    """Start the next render afresh (a file was loaded: its meshes and
    images are other ones).  Only marked here: GPU data is freed in a GPU
    context, at the next render."""
    global _stale
    _stale = True


def samples(scene: bpy.types.Scene) -> int:
    settings = getattr(scene, "fixed_function_render", None)
    return max(1, int(settings.samples)) if settings is not None else 1


def render(engine: bpy.types.RenderEngine, depsgraph: bpy.types.Depsgraph) -> EngineReport:
    """Render the depsgraph's view layer into ``engine``'s result: the
    frame's Render Region (the whole frame without one), each view Blender
    asks for (both eyes of a stereo render), each through its own camera."""
    start = time.perf_counter()
    scene = depsgraph.scene
    state = EngineReport()
    camera = engine.camera_override or scene.camera
    full_width, full_height = render_size(scene)
    x, y, width, height = render_region(scene, full_width, full_height)
    views = result_views(engine, depsgraph)
    if camera is None or camera.type != "CAMERA":
        state.problems.append(f"Scene {scene.name!r} has no camera: nothing drawn")
        for name in views:
            _write(engine, depsgraph, name, np.zeros((height, width, 4), np.float32), None)
        return _finish(engine, state)
    camera = camera.evaluated_get(depsgraph)
    geometry, anything = updated_ids(depsgraph)
    frame = read_frame(depsgraph, geometry, anything)
    state.timings["scene"] = time.perf_counter() - start
    draws = renderer()
    compiled = len(draws.programs.compiled)
    prepared = draws.prepare(frame)
    with_depth = depsgraph.view_layer.use_pass_z
    offsets = sample_offsets(samples(scene))
    result_seconds = 0.0
    area = (x, y, width, height, full_width, full_height)
    for name in views:
        if engine.test_break():
            break
        eye, viewer = None, camera
        if scene.render.use_multiview:  # the view's camera (Multi-View: the one with its suffix), its eye
            engine.active_view_set(name)
            eye, chosen = engine, engine.camera_override
            if chosen is not None and chosen.type == "CAMERA":
                viewer = chosen.evaluated_get(depsgraph)
        view, problem = camera_view(viewer, scene, eye)
        if problem is not None:
            frame.problems.append(problem)
        if scene.render.use_motion_blur and len(offsets) > 1:
            colour, depth = _motion_blurred(engine, depsgraph, viewer, eye, offsets, area, with_depth,
                                            frame.problems)
        else:
            colour, depth = draws.draw(prepared, view.camera_matrix, view.view, region(view.projection, *area),
                                       width, height, offsets, engine.test_break, with_depth,
                                       aperture(viewer, len(offsets)))
        t0 = time.perf_counter()
        _write(engine, depsgraph, name, colour, depth, state.timings)
        result_seconds += time.perf_counter() - t0
    state.timings.update(prepared.timings, result=result_seconds, samples=len(offsets))
    state.problems = list(dict.fromkeys(frame.problems))
    state.compiled = [(describe(key), seconds) for key, seconds in draws.programs.compiled[compiled:]]
    state.timings["total"] = time.perf_counter() - start
    return _finish(engine, state)


def result_views(engine: bpy.types.RenderEngine, depsgraph: bpy.types.Depsgraph) -> list[str]:
    """The views Blender's result holds (one, named "", unless the scene
    renders several: "left" and "right" for Stereo 3D), asked of Blender
    with a result of one pixel, dropped again, as Cycles asks."""
    probe = engine.begin_result(0, 0, 1, 1, layer=depsgraph.view_layer.name)
    try:
        return [view.name for view in probe.views] or [""]
    finally:
        engine.end_result(probe, cancel=True)


def _motion_blurred(engine: bpy.types.RenderEngine, depsgraph: bpy.types.Depsgraph, camera: bpy.types.Object,
                    eye: bpy.types.RenderEngine | None, offsets: np.ndarray, area: tuple[int, int, int, int, int, int],
                    with_depth: bool, problems: list[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Motion blur as GL's accumulation buffer drew it: each sample is the
    scene evaluated at its own time within the shutter
    (``shutter_times``), drawn at its own pixel offset (and lens point),
    and the samples averaged (the depth: the nearest), over ``area``
    (the region and the frame's size, :func:`region`).  The frame is
    evaluated at its own time again afterwards.  Into ``problems``, the
    frame's report: the Blend Layers line of the sample with most."""
    scene = depsgraph.scene
    width, height = area[2], area[3]
    frame, subframe = scene.frame_current, scene.frame_subframe
    times = shutter_times(len(offsets), scene.render.motion_blur_shutter, scene.render.motion_blur_position)
    draws = renderer()
    total = np.zeros((height, width, 4), np.float64)
    depth = np.full((height, width), NO_DEPTH, np.float32) if with_depth else None
    drawn = most = over = 0
    limit = 0
    try:
        for number, when in enumerate(times):
            if engine.test_break():
                break
            whole = math.floor(frame + subframe + when)
            engine.frame_set(whole, frame + subframe + when - whole)
            geometry, anything = updated_ids(depsgraph)
            prepared = draws.prepare(read_frame(depsgraph, geometry, anything))
            seen = camera.original.evaluated_get(depsgraph)
            view, _problem = camera_view(seen, scene, eye)
            lens = aperture(seen, len(offsets))
            sample, sample_depth = draws.draw(prepared, view.camera_matrix, view.view, region(view.projection, *area),
                                              width, height, offsets[number:number + 1], with_depth=with_depth,
                                              lens=None if lens is None else (lens[0][number:number + 1], lens[1]))
            total += sample
            drawn += 1
            limit, most, over = prepared.frame.blend_layers, max(most, prepared.most_layers), \
                max(over, prepared.pixels_over)
            if depth is not None and sample_depth is not None:
                depth = np.minimum(depth, sample_depth)
    finally:
        engine.frame_set(frame, subframe)
    line = layers_line(limit, over, most)
    if line is not None:
        problems.append(line)
    return (total / max(drawn, 1)).astype(np.float32), depth


def _write(engine: bpy.types.RenderEngine, depsgraph: bpy.types.Depsgraph, view: str, colour: np.ndarray,
           depth: np.ndarray | None, timings: dict | None = None) -> None:
    """``colour`` and ``depth`` (the region's size) as ``view``'s result;
    an image of another size than Blender's result is an error, never a
    result silently left empty."""
    height, width = colour.shape[:2]
    t0 = time.perf_counter()
    result = engine.begin_result(0, 0, width, height, layer=depsgraph.view_layer.name, view=view)
    t1 = t2 = time.perf_counter()
    cancel = True
    try:
        if (result.resolution_x, result.resolution_y) != (width, height):
            raise RuntimeError(f"Blender's result is {result.resolution_x} x {result.resolution_y} pixels, "
                               f"the frame drawn {width} x {height}")
        passes = result.layers[0].passes
        passes["Combined"].rect.foreach_set(np.ascontiguousarray(colour, np.float32).ravel())
        t2 = time.perf_counter()
        depth_pass = passes.get("Depth")
        if depth_pass is not None:
            values = depth if depth is not None else np.full((height, width), NO_DEPTH, np.float32)
            depth_pass.rect.foreach_set(np.ascontiguousarray(values, np.float32).ravel())
        cancel = False
    finally:
        t3 = time.perf_counter()
        engine.end_result(result, cancel=cancel)
        if timings is not None:
            timings.update(begin=t1 - t0, set=t2 - t1, end=time.perf_counter() - t3)


def _finish(engine: bpy.types.RenderEngine, state: EngineReport) -> EngineReport:
    report_module.last_report = state
    for line in state.problems:
        engine.report({"WARNING"}, f"Fixed Function: {line}")
    for name, seconds in state.compiled:
        engine.report({"INFO"}, f"Fixed Function: compiled the program for {name} in {seconds * 1e3:.1f} ms")
    return state

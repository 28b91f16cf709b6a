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

from ...core.projection import sample_offsets, shutter_times
from . import report as report_module
from .camera import aperture, camera_view, render_size
from .draw import Renderer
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
    """Render the depsgraph's view layer into ``engine``'s result."""
    start = time.perf_counter()
    scene = depsgraph.scene
    state = EngineReport()
    camera = engine.camera_override or scene.camera
    width, height = render_size(scene)
    if camera is None or camera.type != "CAMERA":
        state.problems.append(f"Scene {scene.name!r} has no camera: nothing drawn")
        _write(engine, depsgraph, np.zeros((height, width, 4), np.float32), None)
        return _finish(engine, state)
    camera = camera.evaluated_get(depsgraph)
    geometry, anything = updated_ids(depsgraph)
    frame = read_frame(depsgraph, geometry, anything)
    state.timings["scene"] = time.perf_counter() - start
    draws = renderer()
    compiled = len(draws.programs.compiled)
    prepared = draws.prepare(frame)
    view, problem = camera_view(camera, scene)
    if problem is not None:
        frame.problems.append(problem)
    if scene.render.use_border:
        frame.problems.append("Render Region is not drawn apart: the whole frame is rendered")
    with_depth = depsgraph.view_layer.use_pass_z
    offsets = sample_offsets(samples(scene))
    if scene.render.use_motion_blur and len(offsets) > 1:
        colour, depth = _motion_blurred(engine, depsgraph, camera, offsets, width, height, with_depth)
    else:
        colour, depth = draws.draw(prepared, view.camera_matrix, view.view, view.projection, width, height,
                                   offsets, engine.test_break, with_depth, aperture(camera, len(offsets)))
    t0 = time.perf_counter()
    _write(engine, depsgraph, colour, depth, state.timings)
    state.timings.update(prepared.timings, result=time.perf_counter() - t0)
    state.problems = list(dict.fromkeys(frame.problems))
    state.compiled = [(describe(key), seconds) for key, seconds in draws.programs.compiled[compiled:]]
    state.timings["total"] = time.perf_counter() - start
    return _finish(engine, state)


def _motion_blurred(engine: bpy.types.RenderEngine, depsgraph: bpy.types.Depsgraph, camera: bpy.types.Object,
                    offsets: np.ndarray, width: int, height: int, with_depth: bool
                    ) -> tuple[np.ndarray, np.ndarray | None]:
    """Motion blur as GL's accumulation buffer drew it: each sample is the
    scene evaluated at its own time within the shutter
    (``shutter_times``), drawn at its own pixel offset (and lens point),
    and the samples averaged (the depth: the nearest).  The frame is
    evaluated at its own time again afterwards."""
    scene = depsgraph.scene
    frame, subframe = scene.frame_current, scene.frame_subframe
    times = shutter_times(len(offsets), scene.render.motion_blur_shutter, scene.render.motion_blur_position)
    draws = renderer()
    total = np.zeros((height, width, 4), np.float64)
    depth = np.full((height, width), np.inf, np.float32) if with_depth else None
    drawn = 0
    try:
        for number, when in enumerate(times):
            if engine.test_break():
                break
            whole = math.floor(frame + subframe + when)
            engine.frame_set(whole, frame + subframe + when - whole)
            geometry, anything = updated_ids(depsgraph)
            prepared = draws.prepare(read_frame(depsgraph, geometry, anything))
            seen = camera.original.evaluated_get(depsgraph)
            view, _problem = camera_view(seen, scene)
            lens = aperture(seen, len(offsets))
            sample, sample_depth = draws.draw(prepared, view.camera_matrix, view.view, view.projection, width,
                                              height, offsets[number:number + 1], with_depth=with_depth,
                                              lens=None if lens is None else (lens[0][number:number + 1], lens[1]))
            total += sample
            drawn += 1
            if with_depth:
                depth = np.minimum(depth, sample_depth)
    finally:
        engine.frame_set(frame, subframe)
    return (total / max(drawn, 1)).astype(np.float32), depth


def _write(engine: bpy.types.RenderEngine, depsgraph: bpy.types.Depsgraph, colour: np.ndarray,
           depth: np.ndarray | None, timings: dict | None = None) -> None:
    height, width = colour.shape[:2]
    t0 = time.perf_counter()
    result = engine.begin_result(0, 0, width, height, layer=depsgraph.view_layer.name)
    t1 = time.perf_counter()
    try:
        passes = result.layers[0].passes
        passes["Combined"].rect.foreach_set(np.ascontiguousarray(colour, np.float32).ravel())
        t2 = time.perf_counter()
        depth_pass = passes.get("Depth")
        if depth_pass is not None:
            values = depth if depth is not None else np.full((height, width), 1e10, np.float32)
            depth_pass.rect.foreach_set(np.ascontiguousarray(values, np.float32).ravel())
    finally:
        t3 = time.perf_counter()
        engine.end_result(result)
        if timings is not None:
            timings.update(begin=t1 - t0, set=t2 - t1, end=time.perf_counter() - t3)


def _finish(engine: bpy.types.RenderEngine, state: EngineReport) -> EngineReport:
    report_module.last_report = state
    for line in state.problems:
        engine.report({"WARNING"}, f"Fixed Function: {line}")
    for name, seconds in state.compiled:
        engine.report({"INFO"}, f"Fixed Function: compiled the program for {name} in {seconds * 1e3:.1f} ms")
    return state

"""``render.py --check``: one frame against the float64 oracle, at the
render's own shading points, for any file the job renders.

What it cannot compare it names, one line each, and leaves out: an engine
other than Cycles and EEVEE, a camera the oracle has no model of (a
panoramic one), a view
layer without the passes it reads, a material whose own output renders in
place of the generated one, pixels several surfaces wrote.  What it
compared it says: how many pixels, of which materials.  A frame passes
when its max error is within the engine's bound (``compare.BOUNDS``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import bpy
import numpy as np

import oracle
from bl_ext.user_default.fixed_function.nodes import material as material_tree

from . import compare, harness, oracle_adapter

if TYPE_CHECKING:
    from .fragments import Fragments

#: Blender's engine name -> the engine the comparison configures and bounds.
ENGINES = {"CYCLES": "CYCLES", "BLENDER_EEVEE": "EEVEE", "BLENDER_EEVEE_NEXT": "EEVEE",
           "FIXED_FUNCTION": "FIXED_FUNCTION"}


class RenderFailed(Exception):
    """The comparison render itself failed (Blender's message)."""


class NotCompared(Exception):
    """What makes a frame impossible to compare (one line); the frame is
    rendered as the job renders it."""


def engine(scene: bpy.types.Scene) -> str | None:
    """The engine the comparison renders and bounds the scene with ("CYCLES"
    or "EEVEE"), None for one it cannot compare."""
    return ENGINES.get(scene.render.engine)


def unchecked(scene: bpy.types.Scene) -> str | None:
    """Why no frame of ``scene`` can be compared (one line), or None."""
    if engine(scene) is None:
        return (f"the {scene.render.engine} engine is not compared (the oracle compares Cycles, EEVEE and the "
                "Fixed Function engine): frames are rendered, not checked")
    camera = scene.camera  # a camera object: the job refuses any other
    if camera.data.type not in ("PERSP", "ORTHO"):
        kind = {"PANO": "panoramic"}.get(camera.data.type, camera.data.type.lower())
        return (f"camera {camera.name!r} is {kind}: the oracle models perspective and orthographic cameras "
                "only, so frames are not checked")
    return None


def configure(scene: bpy.types.Scene) -> None:
    """The comparison's render settings (``harness.configure_exact_render``
    at the file's resolution), and what would make a frame other than the
    view layer's render at the frame's time: motion blur, a border, stereo
    views, the compositor and the sequencer are off."""
    render = scene.render
    scale = render.resolution_percentage
    compared = engine(scene)
    harness.configure_exact_render(scene, max(1, render.resolution_x * scale // 100),
                                   max(1, render.resolution_y * scale // 100), engine=compared)
    if compared == "FIXED_FUNCTION":  # the exact settings (colour management, film) kept for it
        render.engine = compared
        scene.fixed_function_render.samples = 1
    render.use_motion_blur = False
    render.use_border = False
    render.use_multiview = False
    render.use_compositing = False
    render.use_sequencer = False


def compared_layer(scene: bpy.types.Scene) -> bpy.types.ViewLayer:
    """The view layer compared: the window's if it renders, else the first
    that does (the job refuses a scene with none)."""
    current = bpy.context.view_layer if bpy.context.scene == scene else None
    if current is not None and current.use:
        return current
    return next((layer for layer in scene.view_layers if layer.use), scene.view_layers[0])


@dataclass
class FrameCheck:
    """One frame's comparison: the image rendered (to write as the frame),
    the render's seconds, what the JSON summary records, and the lines
    naming what was left out."""

    image: np.ndarray
    seconds: float
    entry: dict = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


def check_frame(scene: bpy.types.Scene, workdir: Path) -> FrameCheck:
    """Render the current frame with the comparison's AOVs and measure it.
    Raises RenderFailed when the render fails."""
    from . import vertex_adapter
    layer = compared_layer(scene)
    reference, vertex = vertex_adapter.render_references(scene, layer)  # the render's own evaluation
    notes = _leave_out(reference, scene)
    compare.add_geometry_aovs(scene, reference.blender_materials, silent=_discarded(reference))
    try:
        # under OSL: its colour at an SVM render's shading points (compare.render_with_points)
        passes, image, seconds = compare.render_with_points(scene, workdir / "check.exr", layer.name)
    except RuntimeError as error:
        raise RenderFailed(str(error).strip().splitlines()[-1] if str(error).strip() else "RuntimeError") from None
    except StopIteration:  # no Combined pass for the layer
        passes, image, seconds = {}, None, 0.0
    missing = [name for name in ("Combined", "ff_material", "ff_position", "ff_normal")
               if compare.pass_named(passes, name) is None]
    if missing:
        raise NotCompared(f"view layer {layer.name!r} wrote no {', '.join(missing)} pass")
    # Pixels no material wrote, if any, need the oracle's own rays (costly on
    # millions of triangles): objects without a material, or a failed shader.
    unwritten = _covered(passes) & (compare.material_numbers(passes, len(reference.materials)) == -1)
    centre = None
    if unwritten.any():
        centre = oracle.cast_camera_rays(reference.mesh, reference.camera, np.array([[0.5, 0.5]]))
        _assign_without_aovs(passes, reference, centre)
    off_faces, candidates = _own_geometry(passes, reference, scene)
    blended = _composited(reference, image)
    errors = compare.aov_errors(image, passes, reference, oracle, apart=off_faces,
                                left_out=None if blended is None else blended.through)
    compared, materials = errors["compared_pixels"], errors["compared_materials"]
    max_error, rms = errors["aov_max"], errors["aov_rms"]
    if vertex is not None and any(m is not None and reference.materials[i] is not None
                                  and m.fixed_function.shade_model != "PIXEL"
                                  for i, m in enumerate(reference.blender_materials)):  # against the per-vertex oracle
        vertex.materials = list(reference.materials)  # what was left out above stays out
        result = vertex_adapter.render_errors(vertex, passes, image,
                                              left_out=None if blended is None else blended.through)
        compared, materials = result["pixels"], result["materials"]
        max_error, rms = result["render_max"], result["render_rms"]
        if result["elsewhere_pixels"]:
            notes.append(f"{result['elsewhere_pixels']} pixels of geometry the per-vertex oracle has no corners of "
                         "(not a mesh: it renders black, as the sync says): not compared")
        apart = result["edge_pixels"] + result["silhouette_pixels"]
        if apart:
            notes.append(f"{apart} pixels on a face's edge or a silhouette, where the render's point may lie on the "
                         "neighbour face: not compared")
    composited = 0
    if blended is not None:
        composited, max_error, rms, materials = _add_composited(blended, reference, engine(scene), notes,
                                                                (compared, max_error, rms, materials))
        compared += composited
    other = int((_covered(passes) & _plain(passes, reference)).sum())
    failed = _silent_materials(passes, reference, centre) if errors["unwritten_pixels"] else []
    finite = bool(np.isfinite(image).all()) and not failed
    if failed:
        notes.append(f"NOT FINITE: {', '.join(map(repr, failed))} wrote none of the pixels the oracle sees "
                     f"{'it' if len(failed) == 1 else 'them'} cover (a shader that failed to compile)")
    elif errors["unwritten_pixels"]:
        notes.append(f"{errors['unwritten_pixels']} covered pixels no material wrote (geometry without a material "
                     "the oracle has no mesh of: a point cloud, a volume): not compared")
    instanced = _instanced_over_bound(errors, reference, scene, off_faces, candidates)
    if instanced:
        notes.append(f"{instanced} pixels over the bound are of a mesh several objects share, scaled unevenly: "
                     "Cycles interpolates its normals before the scale, GL after each corner's (a modifier on the "
                     "object, or Make Single User, gives GL's normals)")
    if errors["apart_pixels"]:
        notes.append(f"{errors['apart_pixels']} pixels whose shading point lies on none of the check's own faces "
                     "(geometry it has no mesh of): not compared")
    if errors["several_pixels"]:
        notes.append(f"{errors['several_pixels']} pixels where several surfaces wrote the comparison's AOVs "
                     "(a ray passed through one): not compared")
    entry = {"compared_pixels": compared, "composited_pixels": composited,
             "compared_materials": [reference.blender_materials[i].name for i in materials],
             "max_error": max_error if compared and np.isfinite(max_error) else None,
             "rms_error": rms if compared and np.isfinite(rms) else None,
             "ambiguous_pixels": errors["ambiguous"], "other_pixels": other,
             "several_pixels": errors["several_pixels"], "unwritten_pixels": errors["unwritten_pixels"],
             "finite": finite}
    return FrameCheck(image, seconds, entry, notes)


#: Where the film's box filter (0.01 px wide) may put a render's ray,
#: about the pixel centre: a pixel is composited alike over its box when its
#: four corners' rays meet the surfaces the centre's meets (an edge that
#: crosses the box leaves one corner on its other side).
BOX_CORNERS = np.array([[0.5 + dx, 0.5 + dy] for dx in (-0.0051, 0.0051) for dy in (-0.0051, 0.0051)])


@dataclass
class Composited:
    """Pixels whose centre's ray meets a blended surface first (N,), each
    compared with the oracle's composite of the surfaces along it: the
    colour (N, 3), which pixels to compare (unambiguous, the same surfaces
    over the film's box) and each layer's material along the rays."""

    through: np.ndarray
    colour: np.ndarray
    steady: np.ndarray
    error: np.ndarray
    #: each layer's material per ray (N,), -1 where the ray met none
    layer_materials: list[np.ndarray]
    #: how many blended surfaces each ray met (N,)
    blended_layers: np.ndarray
    #: the materials whose texture the oracle cannot sample (fed through
    #: other nodes than an Image Texture: ``engine_check.untextured_materials``), by
    #: name, and the rays that met one (N,)
    untextured: dict[str, str]
    meets_untextured: np.ndarray


def _composited(reference: oracle_adapter.OracleScene, image: np.ndarray) -> Composited | None:
    """The frame's pixels through blended surfaces against the oracle's
    composite (``oracle.composite``: the surfaces along the pixel centre's
    ray, back to front, as GL draws them sorted), None when no material
    blends.  A shading point's AOVs cannot stand for them: Cycles sums
    every surface's along the ray, EEVEE's blended surfaces write none."""
    from . import engine_check
    materials = reference.materials
    blended = [i for i, m in enumerate(materials) if m is not None and getattr(m, "blend", "OPAQUE") != "OPAQUE"]
    if not blended:
        return None
    mesh = oracle.without_discarded(reference.mesh, materials)

    def texture_at(surface):
        return engine_check.texture_input(reference, surface)

    def layers(offsets, triangles):
        return oracle.composite(mesh, reference.camera, offsets, materials, reference.lights_per_material,
                                reference.scene, texture_at, layer_triangles=triangles)
    triangles: list[np.ndarray] = []
    colour, _hit, ambiguous = layers(np.array([[0.5, 0.5]]), triangles)
    index = np.asarray(reference.mesh.material_index)
    layer_materials = [np.where(layer >= 0, index[np.maximum(layer, 0)], -1) for layer in triangles]
    through = np.isin(layer_materials[0], blended)
    steady = ~ambiguous
    for corner in BOX_CORNERS:
        others: list[np.ndarray] = []
        _colour, _hit, corner_ambiguous = layers(corner[None], others)
        steady &= ~corner_ambiguous & _same_layers(triangles, others)
    error = np.abs(image[..., :3].reshape(-1, 3) - colour).max(axis=-1)
    count = sum(np.isin(layer, blended) for layer in layer_materials)
    untextured = engine_check.untextured_materials(reference)
    numbers = [i for i, m in enumerate(reference.blender_materials) if m is not None and m.name in untextured]
    meets = np.any([np.isin(layer, numbers) for layer in layer_materials], axis=0)
    return Composited(through, colour, steady, error, layer_materials, count, untextured, meets)


def _same_layers(first: list[np.ndarray], second: list[np.ndarray]) -> np.ndarray:
    """Rays (N,) that met the same triangles, layer by layer."""
    count = max(len(first), len(second))
    none = np.full(len(first[0]), -1)
    same = np.ones(len(first[0]), bool)
    for k in range(count):
        same &= (first[k] if k < len(first) else none) == (second[k] if k < len(second) else none)
    return same


def _add_composited(blended: Composited, reference: oracle_adapter.OracleScene, compared_engine: str | None,
                    notes: list[str], aov: tuple[int, float, float, list]) -> tuple[int, float, float, list]:
    """The composited pixels' count, and the frame's max and RMS error and
    compared materials with them, from those of the AOV comparison; lines
    for what was left out.  EEVEE sorts blended objects, not fragments
    (docs/manual/settings.md#blending): through it, a pixel with one blended
    surface on its ray is compared, one with several is not."""
    compared, max_error, rms, materials = aov
    per_vertex = [m.name for i, m in enumerate(reference.blender_materials)
                  if m is not None and reference.materials[i] is not None
                  and m.fixed_function.shade_model != "PIXEL"]
    through = int(blended.through.sum())
    if reference.holdout is not None and reference.holdout.any():
        notes.append(f"{through} pixels through blended surfaces, in a frame with a holdout (the oracle's "
                     "composite has none): not compared")
        return 0, max_error, rms, materials
    if per_vertex:
        notes.append(f"{through} pixels through blended surfaces, in a frame with per-vertex materials "
                     f"({', '.join(map(repr, per_vertex))}) the composite does not light per vertex: not compared")
        return 0, max_error, rms, materials
    untextured = blended.through & blended.meets_untextured
    if untextured.any():
        names = ", ".join(repr(name) for name in blended.untextured)
        notes.append(f"{int(untextured.sum())} pixels through blended surfaces meet a texture fed through other "
                     f"nodes than an Image Texture ({names}), which the oracle does not sample: not compared")
    layered = blended.through & ~untextured & (blended.blended_layers > 1)
    if compared_engine != "EEVEE":
        layered[:] = False
    elif layered.any():
        notes.append(f"{int(layered.sum())} pixels through several blended surfaces, which EEVEE sorts by object, "
                     "not by fragment: not compared")
    use = blended.through & blended.steady & ~untextured & ~layered
    unsteady = through - int(use.sum()) - int(untextured.sum()) - int(layered.sum())
    if unsteady:
        notes.append(f"{unsteady} pixels through blended surfaces on an edge or ambiguous: not compared")
    count = int(use.sum())
    if not count:
        return 0, max_error, rms, materials
    errors = blended.error[use]
    seen = set(materials)
    for layer in blended.layer_materials:
        seen |= set(np.unique(layer[use & (layer >= 0)]).tolist())
    rms = float(np.sqrt((rms ** 2 * compared + float(np.sum(errors ** 2))) / (compared + count)))
    worst = float(errors.max())
    return count, max(max_error, worst) if compared else worst, rms, sorted(seen)


def _instanced_over_bound(errors: dict, reference: oracle_adapter.OracleScene, scene: bpy.types.Scene,
                         off_faces: np.ndarray, candidates) -> int:
    """How many pixels over the bound lie on a mesh Cycles instances at an
    uneven scale (``OracleScene.object_space_normals``), where the node
    path cannot give GL's normal."""
    flags = reference.object_space_normals
    bound = compare.BOUNDS.get(engine(scene), 0.0)
    if flags is None or not flags.any() or not errors["compared_pixels"] or errors["aov_max"] <= bound:
        return 0
    on = np.zeros(reference.camera.width * reference.camera.height, bool)
    on[candidates.pixel[flags[candidates.triangle]]] = True
    return int((on & ~off_faces & (errors["error_image"] > bound)).sum())


def _own_geometry(passes: dict, reference: oracle_adapter.OracleScene,
                  scene: bpy.types.Scene) -> tuple[np.ndarray, "Fragments"]:
    """The check's own normal and facing at each pixel's shading point, in
    place of the render's (its normal and backfacing passes are replaced):
    the normal of the face of the check's geometry the point lies on, each
    corner's own normal transformed and interpolated, as GL does, so a
    wrong normal in the render is an error, not the reference.  Returns the
    covered pixels whose point lies on none of its faces (N,), and the
    check's candidate faces (``fragments.rasterise``)."""
    from . import engine_check, fragments
    # a material the alpha test discards whole is no face a point may lie on: the render shows what is behind it
    candidates = fragments.rasterise(oracle.without_discarded(reference.mesh, reference.materials).triangles,
                                     reference.camera, *engine_check.clip_range(scene))
    measured, moved, _turned = compare.aov_measurement(passes, oracle, len(reference.materials))
    written = _covered(passes) & (measured.material_index >= 0)
    found, _weights, normal, back = fragments.locate(reference.mesh, candidates, measured.position, written, moved)
    at = found >= 0
    shape = harness.combined(passes).shape[:2]
    stored = np.where(back[:, None], -normal, normal)  # the render stores it flipped where seen from behind
    for name, column, values in (("ff_normal", slice(0, 3), stored), ("ff_backfacing", 0, back),
                                 (compare.FINE["ff_normal"][0], slice(0, 3), None)):
        key = next((k for k in passes if k.endswith("." + name) or k == name), None)
        if key is None:
            continue
        flat = np.array(passes[key], dtype=np.float64).reshape(-1, passes[key].shape[-1])
        if values is None:  # the low-order digits (EEVEE's film), made those of the check's normal
            scaled = stored * compare.FINE["ff_normal"][2]
            values = scaled - np.floor(scaled)
        flat[at, column] = values[at]
        passes[key] = flat.reshape(shape + (flat.shape[-1],))
    return written & ~at, candidates


def _leave_out(reference: oracle_adapter.OracleScene, scene: bpy.types.Scene) -> list[str]:
    """Materials the render does not light with the generated tree, set to
    None in ``reference`` (compared as materials without fixed-function
    lighting), one line each: an artist's output for the engine that wins
    over the generated one, or no node tree at all."""
    notes = []
    target = engine(scene)
    for index, material in enumerate(reference.blender_materials):
        if material is None or reference.materials[index] is None:
            continue
        if material.node_tree is None:
            notes.append(f"material {material.name!r} has no node tree: not compared")
        elif target in material_tree.shadowed_engines(material):
            notes.append(f"material {material.name!r} has a {target} output of its own, which renders "
                         "instead of the fixed-function lighting: not compared")
        else:
            continue
        reference.materials[index] = None
    return notes


def _discarded(reference: oracle_adapter.OracleScene) -> set[bpy.types.Material]:
    """The materials whose every fragment the alpha test discards (GL draws
    nothing of them: ``oracle.without_discarded``)."""
    return {reference.blender_materials[i] for i, m in enumerate(reference.materials)
            if m is not None and not oracle.per_point_alpha(m) and not oracle.passes_alpha_test(m)}


def _covered(passes: dict) -> np.ndarray:
    return harness.combined(passes)[..., 3].reshape(-1) > 0.5


def _plain(passes: dict, reference: oracle_adapter.OracleScene) -> np.ndarray:
    """Pixels of materials without fixed-function lighting (and objects
    without a material), by the number their AOV carries."""
    index = compare.material_numbers(passes, len(reference.materials))
    plain = np.array([m is None for m in reference.materials] + [False], bool)
    return plain[np.where(index >= 0, index, len(plain) - 1)]


def _silent_materials(passes: dict, reference: oracle_adapter.OracleScene, centre) -> list[str]:
    """The fixed-function materials that wrote no pixel though the oracle's
    rays through the pixel centres meet them at a few: a shader that failed
    to compile renders black and writes no AOV.  (A covered pixel no
    material wrote is not one by itself: Blender's default surface of
    geometry the oracle has no mesh of writes none either.)"""
    written = set(compare.material_numbers(passes, len(reference.materials)).tolist())
    written |= {i for i, m in enumerate(reference.materials)  # EEVEE's blended surfaces write no AOV
                if m is not None and getattr(m, "blend", "OPAQUE") != "OPAQUE"}
    written |= {reference.blender_materials.index(m) for m in _discarded(reference)}
    seen = np.bincount(centre.material_index[centre.hit & (centre.material_index >= 0)],
                       minlength=len(reference.materials))
    return [reference.blender_materials[i].name for i, m in enumerate(reference.materials)
            if m is not None and seen[i] >= 4 and i not in written]


def _assign_without_aovs(passes: dict, reference: oracle_adapter.OracleScene, centre) -> None:
    """Objects without a material, or whose material has no node tree,
    render Blender's default surface, which writes no AOV: their pixels
    (where the oracle's ray through the pixel centre, ``centre``, or a
    neighbour's, meets such an object) get that entry's number, so the
    comparison counts them apart, not as a failed shader."""
    camera = reference.camera
    slots = [i for i, m in enumerate(reference.blender_materials) if m is None or m.node_tree is None]
    if not slots:
        return
    bare = (centre.hit & np.isin(centre.material_index, slots)).reshape(camera.height, camera.width)
    padded = np.pad(bare, 1)
    near = np.zeros_like(bare)
    for dy in range(3):
        for dx in range(3):
            near |= padded[dy:dy + camera.height, dx:dx + camera.width]
    aov = compare.pass_named(passes, "ff_material")
    hit = harness.combined(passes)[..., 3] > 0.5
    unwritten = hit & (np.rint(aov[..., 0]) == 0) & near
    aov[unwritten] = (slots[0] + 1, slots[0] + 1, slots[0] + 1, 1.0)

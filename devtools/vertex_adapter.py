"""A Blender scene as the per-vertex oracle sees it (tests and tools only).

Every rendering mesh's loop triangles in world space with their corners'
own normals (``Mesh.corner_normals``: split normals) and each triangle's
provoking corner (its face's last), from the evaluated depsgraph; and, per
object, the corner colours the generated modifier stored, to compare with
the oracle's corner by corner.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from bl_ext.user_default.fixed_function.addon import scene_state
from oracle import vertex
from bl_ext.user_default.fixed_function.core.lighting import LightParams, MaterialParams, SceneParams, normalize
from bl_ext.user_default.fixed_function.nodes import vertex_material

from . import oracle_adapter

#: The corners' float32 lighting in Geometry Nodes against float64.
CORNER_TOLERANCE = 1e-5
#: A pixel: that, the film's rounding and the interpolation in float32.
RENDER_TOLERANCE = 1e-4


@dataclass
class Corners:
    """One object's corners in world space, with the stored colours."""

    name: str
    position: np.ndarray   # (C, 3)
    normal: np.ndarray     # (C, 3) unit
    provoking: np.ndarray  # (C,) the index of the last corner of each corner's face
    material_index: np.ndarray  # (C,) into VertexScene.materials
    front: np.ndarray | None    # (C, 3) stored colours, None if the attribute is missing
    back: np.ndarray | None
    colour: np.ndarray          # (C, 3) each corner's current colour (glColor), zero where none is read
    front_specular: np.ndarray | None = None  # stored specular parts (separate specular)
    back_specular: np.ndarray | None = None
    alpha: np.ndarray | None = None  # (C,) the current colour's alpha (glColor4's), one where none is read


@dataclass
class VertexScene:
    mesh: vertex.VertexMesh
    corners: list[Corners]
    camera: object
    materials: list[MaterialParams | None]
    shade_models: list[str]
    lights_per_material: list[list[LightParams]]
    scene: SceneParams
    blender_materials: list
    #: each loop triangle's triangle in the ``oracle_adapter`` scene it was
    #: made with (-1: one it has none of, a zero-scale object's)
    oracle_triangle: np.ndarray | None = None

    def render(self, positions: np.ndarray | None = None, normals: np.ndarray | None = None,
               colour: np.ndarray | None = None, texture: np.ndarray | None = None) -> dict:
        return vertex.render(self.mesh, self.camera, self.materials, self.shade_models, self.lights_per_material,
                             self.scene, positions, normals, colour, texture)

    def corner_reference(self, corners: Corners) -> vertex.CornerColours:
        """The oracle's colours of every corner of ``corners`` (for FLAT
        materials, of its face's last corner), and ambiguity."""
        count = len(corners.position)
        out = vertex.CornerColours(*(np.zeros((count, 3)) for _ in range(4)), np.zeros(count, bool))
        for index, material in enumerate(self.materials):
            sel = corners.material_index == index
            if material is None or not sel.any() or self.shade_models[index] == "PIXEL":
                continue
            source = corners.provoking[sel] if self.shade_models[index] == "FLAT" else np.nonzero(sel)[0]
            c = vertex.corner_colours(corners.position[source], corners.normal[source], material,
                                      self.lights_per_material[index], self.scene, self.camera.matrix,
                                      corners.colour[source])
            for name in ("front", "back", "front_specular", "back_specular", "ambiguous"):
                getattr(out, name)[sel] = getattr(c, name)
        return out


def _attribute(mesh: bpy.types.Mesh, name: str) -> np.ndarray | None:
    attribute = mesh.attributes.get(name)
    if attribute is None or attribute.domain != "CORNER":
        return None
    values = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", values)
    return values.reshape(-1, 4)[:, :3].astype(float)


def _current_colours(evaluated, mesh: bpy.types.Mesh, corner_verts: np.ndarray, slots: list,
                     corner_slot: np.ndarray, corner_face: np.ndarray) -> np.ndarray:
    """Each corner's current colour and its alpha (C, 4), as its material
    reads it: a colour attribute (by name, or the default one) or the
    object's colour; (0, 0, 0, 1) where it reads none."""
    colours = np.zeros((len(corner_verts), 4))
    colours[:, 3] = 1.0
    for number, material in enumerate(slots):
        source = oracle_adapter.colour_source(material)
        sel = corner_slot == number
        if source is None or not sel.any():
            continue
        if source == "OBJECT":
            colours[sel] = tuple(evaluated.color)[:4]
            continue
        name = source.partition(":")[2] or mesh.color_attributes.default_color_name or ""
        attribute = mesh.attributes.get(name)  # color_attributes leaves face attributes out
        if attribute is None or attribute.domain not in ("POINT", "CORNER", "FACE") \
                or "COLOR" not in attribute.data_type:
            continue
        values = np.empty(len(attribute.data) * 4)
        attribute.data.foreach_get("color", values)
        values = values.reshape(-1, 4)
        by_corner = {"POINT": values[corner_verts] if attribute.domain == "POINT" else None,
                     "FACE": values[corner_face] if attribute.domain == "FACE" else None}.get(attribute.domain)
        colours[sel] = (values if by_corner is None else by_corner)[sel]
    return colours


def vertex_scene(scene: bpy.types.Scene, layer: bpy.types.ViewLayer | None = None,
                 depsgraph: bpy.types.Depsgraph | None = None,
                 base: oracle_adapter.OracleScene | None = None) -> VertexScene:
    """Every rendering mesh of a view layer (the current one by default),
    per corner and per loop triangle, with the materials' parameters and
    shade models; from ``depsgraph`` (the layer's own by default), with
    ``base`` the ``oracle_adapter`` scene of the same depsgraph where it is
    made already."""
    if layer is None:
        layer = bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]
    if base is None:
        base = oracle_adapter.oracle_scene(scene, layer=layer, depsgraph=depsgraph)
    context = scene_state.gather(scene, layer)
    depsgraph = layer.depsgraph if depsgraph is None else depsgraph
    index_of = {m: i for i, m in enumerate(base.blender_materials)}
    sources = base.instances if base.instances is not None else np.zeros(0, np.int64)
    ordinals, firsts, counts = np.unique(sources, return_index=True, return_counts=True)
    oracle_range = {int(o): (int(f), int(c)) for o, f, c in zip(ordinals, firsts, counts)}  # contiguous
    parts, corner_sets, oracle_triangles = [], [], []
    for ordinal, inst in enumerate(depsgraph.object_instances):
        evaluated = inst.object
        if evaluated.type != "MESH" or evaluated.original.type != "MESH":
            continue  # a font, curve or metaball evaluates to a mesh, but no modifier lights its corners
        instancer = inst.parent.original if inst.is_instance and inst.parent is not None else None
        if oracle_adapter.camera_sees(inst, layer) is None or not context.renders(evaluated.original, instancer):
            continue
        m = np.array(inst.matrix_world, float)
        mesh = evaluated.to_mesh()
        try:
            mesh.calc_loop_triangles()
            verts = np.empty(len(mesh.vertices) * 3)
            mesh.vertices.foreach_get("co", verts)
            corner_verts = np.empty(len(mesh.loops), np.int32)
            mesh.loops.foreach_get("vertex_index", corner_verts)
            normals = np.empty(len(mesh.loops) * 3)
            mesh.corner_normals.foreach_get("vector", normals)
            starts = np.empty(len(mesh.polygons), np.int32)
            totals = np.empty(len(mesh.polygons), np.int32)
            mesh.polygons.foreach_get("loop_start", starts)
            mesh.polygons.foreach_get("loop_total", totals)
            face_materials = np.empty(len(mesh.polygons), np.int32)
            mesh.polygons.foreach_get("material_index", face_materials)
            tri_loops = np.empty(len(mesh.loop_triangles) * 3, np.int32)
            mesh.loop_triangles.foreach_get("loops", tri_loops)
            tri_faces = np.empty(len(mesh.loop_triangles), np.int32)
            mesh.loop_triangles.foreach_get("polygon_index", tri_faces)
            front, back = _attribute(mesh, vertex_material.FRONT), _attribute(mesh, vertex_material.BACK)
            specular = (_attribute(mesh, vertex_material.FRONT_SPECULAR),
                        _attribute(mesh, vertex_material.BACK_SPECULAR))
            slots = [s.material.original if s.material is not None else None
                     for s in evaluated.material_slots] or [None]
            corner_slot = np.minimum(np.repeat(face_materials, totals), len(slots) - 1)
            colour4 = _current_colours(evaluated, mesh, corner_verts, slots, corner_slot,
                                       np.repeat(np.arange(len(totals)), totals))
            colour, alpha = colour4[:, :3], colour4[:, 3]
        finally:
            evaluated.to_mesh_clear()
        position = verts.reshape(-1, 3)[corner_verts] @ m[:3, :3].T + m[:3, 3]
        normal = normalize(normals.reshape(-1, 3) @ np.linalg.inv(m[:3, :3]))  # n' = M^-T n
        face_of_corner = np.repeat(np.arange(len(starts)), totals)
        provoking = (starts + totals - 1)[face_of_corner]
        slot_of_face = np.minimum(face_materials, len(slots) - 1)
        global_of_slot = np.array([index_of.get(mat, -1) for mat in slots])
        corner_material = global_of_slot[slot_of_face][face_of_corner]
        corner_sets.append(Corners(evaluated.original.name, position, normal, provoking, corner_material, front, back,
                                   colour, *specular, alpha=alpha))
        loops = tri_loops.reshape(-1, 3)
        winding = np.sign(np.linalg.det(m[:3, :3])) or 1.0
        last = (starts + totals - 1)[tri_faces]
        parts.append((position[loops], normal[loops], np.full(len(loops), winding),
                      global_of_slot[slot_of_face[tri_faces]], position[last], normal[last], colour[loops],
                      colour[last], alpha[loops], alpha[last]))
        first, count = oracle_range.get(ordinal, (0, -1))  # the oracle's triangles of this instance, in order
        oracle_triangles.append(np.arange(first, first + count) if count == len(loops) else np.full(len(loops), -1))
    if parts:
        vmesh = vertex.VertexMesh(*(np.concatenate(arrays) for arrays in zip(*parts)))
    else:
        empty = np.zeros((0, 3, 3))
        vmesh = vertex.VertexMesh(empty, empty, np.zeros(0), np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)),
                                  empty, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0))
    shade_models = [m.fixed_function.shade_model if m is not None and base.materials[i] is not None else "PIXEL"
                    for i, m in enumerate(base.blender_materials)]
    return VertexScene(vmesh, corner_sets, base.camera, base.materials, shade_models, base.lights_per_material,
                       base.scene, base.blender_materials,
                       np.concatenate(oracle_triangles) if oracle_triangles else np.zeros(0, np.int64))


def render_references(scene: bpy.types.Scene, layer: bpy.types.ViewLayer | None = None
                      ) -> tuple[oracle_adapter.OracleScene, VertexScene | None]:
    """The oracle's scene of ``layer`` (the current view layer by default)
    from the final render's own evaluation (``evaluation.for_render``:
    render modifier levels and visibility), and the per-vertex oracle's
    where a material is lit per vertex (else None), of the same triangles."""
    from . import evaluation
    if layer is None:
        layer = bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]

    def read(depsgraph):
        pixel = oracle_adapter.oracle_scene(scene, layer=layer, depsgraph=depsgraph)
        per_vertex = any(m is not None and pixel.materials[i] is not None and m.fixed_function.shade_model != "PIXEL"
                         for i, m in enumerate(pixel.blender_materials))
        return pixel, vertex_scene(scene, layer, depsgraph, base=pixel) if per_vertex else None
    return evaluation.for_render(scene, layer, read)


#: A render's shading point farther than this (relative to its distance
#: from the origin) from the oracle ray's hit lies on other geometry.
SAME_POINT = 1e-3

#: A render's shading point within this barycentric weight of the oracle
#: ray's triangle's edge, or outside it, may lie on the neighbour: across a
#: face edge the colour may jump (flat faces, split normals, FLAT), so it is
#: counted apart (``edge_pixels``), not compared.  (Cycles was seen to give a
#: point 3e-5 inside one face the other face's colour.)
EDGE_MARGIN = 1e-4


def measure(scene: bpy.types.Scene, path, render: bool = True) -> dict:
    """Sync, then compare the corner colours the modifiers stored with the
    oracle's, corner by corner; with ``render``, render to ``path`` and
    compare every covered pixel away from silhouettes with the oracle's
    interpolation at the render's own shading points."""
    from . import compare, harness
    bpy.ops.fixed_function.sync()
    reference = vertex_scene(scene)
    result: dict = {"corners": {}, "corner_max": 0.0, "missing": []}
    for corners in reference.corners:
        expected = reference.corner_reference(corners)
        vertex_lit = np.isin(corners.material_index, [i for i, m in enumerate(reference.shade_models)
                                                      if m != "PIXEL" and reference.materials[i] is not None])
        if not vertex_lit.any():
            continue
        if corners.front is None:
            result["missing"].append(corners.name)
            continue
        use = vertex_lit & ~expected.ambiguous
        err = np.abs(corners.front - expected.front).max(axis=-1)
        if reference.scene.two_sided:
            if corners.back is None:
                result["missing"].append(corners.name + " (back)")
                continue
            err = np.maximum(err, np.abs(corners.back - expected.back).max(axis=-1))
        separate = any(vertex.separate_specular(m, reference.scene) for i, m in enumerate(reference.materials)
                       if m is not None and reference.shade_models[i] != "PIXEL")
        if separate:
            if corners.front_specular is None:
                result["missing"].append(corners.name + " (specular)")
                continue
            err = np.maximum(err, np.abs(corners.front_specular - expected.front_specular).max(axis=-1))
            if reference.scene.two_sided and corners.back_specular is not None:
                err = np.maximum(err, np.abs(corners.back_specular - expected.back_specular).max(axis=-1))
        worst = float(np.max(err[use])) if use.any() else 0.0
        worst = worst if np.isfinite(worst) else np.inf  # a NaN corner is the worst error, never hidden by max()
        result["corners"][corners.name] = (worst, int(use.sum()), int((vertex_lit & expected.ambiguous).sum()))
        result["corner_max"] = max(result["corner_max"], worst)
    result["reference"] = reference
    if not render:
        return result
    compare.add_geometry_aovs(scene, reference.blender_materials)
    passes, seconds = harness.render_passes(scene, path)
    result.update(render_errors(reference, passes), seconds=seconds)
    return result


def render_errors(reference: VertexScene, passes: dict, image: np.ndarray | None = None,
                  left_out: np.ndarray | None = None) -> dict:
    """A render's passes (with ``compare``'s AOVs) against ``reference`` at
    the render's own shading points: per-vertex materials interpolated over
    the oracle ray's loop triangle, per-pixel ones shaded there.  ``image``
    is the colour measured when it is not the passes' own (an OSL render's,
    whose shading points come from an SVM render: compare.render_with_points);
    ``left_out`` (N,) pixels compared otherwise (through blended surfaces)."""
    import oracle

    from . import compare, harness
    image = harness.combined(passes) if image is None else image
    surface = compare.aov_surface(passes, oracle, len(reference.materials))
    colour, texture = compare.aov_inputs(passes)
    ref = reference.render(surface.position, surface.normal, colour, texture)
    hit = image[..., 3] > 0.5
    materials = surface.material_index.reshape(hit.shape)
    # The render's shading point on the oracle's surface: not where the render
    # shows geometry the oracle has no corners of (a font, a curve, a
    # metaball in a vertex-lit material: it renders black) in front of it.
    points = surface.position.reshape(ref["position"].shape)
    gap = np.linalg.norm(points - ref["position"], axis=-1)
    elsewhere = hit & ref["hit"] & (gap > SAME_POINT * (1.0 + np.linalg.norm(ref["position"], axis=-1)))
    inner = (hit & ref["hit"] & ~elsewhere & (materials != compare.SEVERAL)
             & ~compare.silhouette_mask(hit, materials))
    on_edge = ref["weights"].min(axis=-1) < EDGE_MARGIN
    if left_out is not None:
        inner &= ~left_out.reshape(hit.shape)
    use = inner & ~ref["ambiguous"] & ~on_edge
    err = np.abs(image[..., :3] - ref["image"]).max(axis=-1)
    silhouette = (hit & ref["hit"] & ~inner & ~elsewhere & ~ref["ambiguous"] & ~on_edge
                  & (materials != compare.SEVERAL))
    return dict(image=image, oracle=ref["image"], finite=bool(np.isfinite(image).all()),
                covered=int(hit.sum()), pixels=int(use.sum()), materials=sorted(set(materials[use].tolist())),
                elsewhere_pixels=int(elsewhere.sum()),
                edge_pixels=int((inner & on_edge).sum()), silhouette_pixels=int(silhouette.sum()),
                render_max=float(err[use].max()) if use.any() else 0.0,
                render_rms=float(np.sqrt(np.mean(err[use] ** 2))) if use.any() else 0.0,
                silhouette_max=float(err[silhouette].max()) if silhouette.any() else 0.0,
                edge_max=float(err[inner & on_edge].max()) if (inner & on_edge).any() else 0.0,
                film_bits=int(round(-np.log2(compare.film_epsilon(passes)))) + 1)


def panel_result(scene: bpy.types.Scene, path) -> dict:
    """:func:`measure` in the main job's terms (``compare.aov_errors``' keys):
    *renderer* is every pixel away from silhouettes, *silhouette* the rest the
    oracle's ray also hit; the band is the pixels on a face edge (``EDGE_MARGIN``)."""
    result = measure(scene, path)
    return {"image": result["image"], "seconds": result["seconds"],
            "finite": result["finite"] and not result["missing"] and result["corner_max"] <= 1e-4,
            "aov_interior_max": max(result["render_max"], result["corner_max"]), "aov_rms": result["render_rms"],
            "aov_silhouette_max": result["silhouette_max"], "aov_band_pixels": result["edge_pixels"],
            "aov_band_fraction": result["edge_pixels"] / max(result["covered"], 1),
            "aov_band_max": result["edge_max"], "film_bits": result["film_bits"]}

"""Meshes read once, uploaded once, drawn every frame.

A mesh is read from the evaluated depsgraph (positions, corner normals,
faces, loop triangles, and what a material reads of it: a colour
attribute, texture coordinates), turned into vertex streams by
``core.streams`` and uploaded as a vertex and an index buffer.  It is read
again only for an object whose geometry the depsgraph says changed
(``depsgraph.updates``, ``is_updated_geometry``); since a render of its own
(each F12, each frame the batch job renders) starts a depsgraph that calls
everything changed, a flagged mesh is first compared with what was
uploaded, array by array, and uploaded again only if it differs.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy
import gpu
import numpy as np

from ...core.streams import MeshArrays, Stream, stream

#: Texture coordinates a material reads: ("UV", name or "" for the render
#: UV map), ("GENERATED",) or ("OBJECT",).
Coordinates = tuple


@dataclass(frozen=True)
class StreamSpec:
    """Which stream a material draws from: its kind (``core.streams``),
    the colour attribute it reads (None: none; "": the mesh's default) and
    its texture coordinates (None: none)."""

    kind: str
    colour: str | None = None
    coordinates: Coordinates | None = None


@dataclass
class Uploaded:
    """A stream on the GPU: the batch, and each slot's range of indices."""

    batch: gpu.types.GPUBatch | None
    ranges: dict[int, tuple[int, int]]
    vertices: int
    triangles: int
    #: the mesh's positions' bounding box in its own space (2, 3), None
    #: where they are not all finite (blending's screen box: ``draw``)
    bounds: np.ndarray | None = None


@dataclass
class Geometry:
    """One mesh: what its geometry is made from (``fingerprint``), its
    arrays as read, and its streams by spec."""

    fingerprint: tuple
    base: MeshArrays
    extras: dict = field(default_factory=dict)  # StreamSpec -> (colours, uvs) as read
    streams: dict = field(default_factory=dict)  # StreamSpec -> Uploaded


class MeshCache:
    """Uploaded meshes by geometry key (``geometry_key``).  ``reads`` and
    ``uploads`` count what was read from Blender and sent to the GPU, for
    the report and the tests."""

    def __init__(self):
        self.geometries: dict[tuple, Geometry] = {}
        self.reads = 0
        self.uploads = 0

    def uploaded(self, key: tuple, mesh: bpy.types.Mesh, spec: StreamSpec, slots: int, flagged: bool) -> Uploaded:
        """The stream of ``mesh`` for ``spec``: from the cache unless
        ``flagged`` (the depsgraph says its geometry changed) and its arrays
        differ from those uploaded."""
        geometry = self.geometries.get(key)
        if geometry is not None and flagged:
            if not _same(fingerprint(mesh), geometry.fingerprint):
                geometry = None
            elif spec in geometry.extras and not _same(read_extras(mesh, spec), geometry.extras[spec]):
                geometry.streams.pop(spec, None)
                geometry.extras.pop(spec, None)
        if geometry is None:
            geometry = self.geometries[key] = Geometry(fingerprint(mesh), read_mesh(mesh))
            self.reads += 1
        if spec not in geometry.streams:
            extras = geometry.extras.get(spec) or read_extras(mesh, spec)
            geometry.extras[spec] = extras
            colours, uvs = extras
            arrays = MeshArrays(**{**geometry.base.__dict__, "colours": colours, "uvs": uvs})
            geometry.streams[spec] = upload(stream(arrays, spec.kind, slots))
            geometry.streams[spec].bounds = bounds(geometry.base.positions)
            self.uploads += 1
        return geometry.streams[spec]

    def keep_only(self, keys: set) -> None:
        """Forget meshes no longer drawn."""
        for key in [k for k in self.geometries if k not in keys]:
            del self.geometries[key]


def geometry_key(obj: bpy.types.Object, data) -> tuple:
    """What identifies a drawn mesh across frames: an unmodified mesh by its
    datablock (objects and instances sharing it share one upload), a mesh
    only evaluation made by its object."""
    original = getattr(data, "original", None)
    if original is not None and original is not data and obj.type == "MESH":
        return ("mesh", original.name_full, obj.original.data.name_full if obj.original.data else "")
    return ("object", obj.original.name_full, getattr(data, "name_full", ""), obj.type)


#: The attributes a mesh's positions, corner normals and loop triangles are
#: computed from (with the face offsets): equal, and so is the geometry.
FINGERPRINT = ("position", ".corner_vert", ".corner_edge", ".edge_verts", "sharp_face", "sharp_edge",
               "material_index", "custom_normal")
#: How each attribute type is read: its field, values per element, array type.
FIELDS = {"FLOAT": ("value", 1, np.float32), "INT": ("value", 1, np.int32), "INT8": ("value", 1, np.int32),
          "BOOLEAN": ("value", 1, bool), "FLOAT_VECTOR": ("vector", 3, np.float32),
          "FLOAT2": ("vector", 2, np.float32), "INT32_2D": ("value", 2, np.int32),
          "INT16_2D": ("value", 2, np.int32), "FLOAT_COLOR": ("color", 4, np.float32),
          "BYTE_COLOR": ("color", 4, np.float32), "QUATERNION": ("value", 4, np.float32)}


def fingerprint(mesh: bpy.types.Mesh) -> tuple:
    """What the mesh's geometry is made from, read directly (a few
    milliseconds for a million corners): an evaluation that only added
    attributes (the node path's per-vertex lighting) leaves it equal."""
    starts = np.empty(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    arrays: list[tuple | None] = []
    for name in FINGERPRINT:
        attribute = mesh.attributes.get(name)
        if attribute is None or attribute.data_type not in FIELDS:
            arrays.append(None if attribute is None else (attribute.domain, attribute.data_type))
            continue
        field_name, width, dtype = FIELDS[attribute.data_type]
        arrays.append((attribute.domain, attribute.data_type, _attribute(mesh, name, field_name, width, dtype)))
    return (len(mesh.vertices), len(mesh.loops), starts, tuple(arrays))


def _same(a, b) -> bool:
    """Equal nested tuples of arrays and plain values (NaN equal to NaN)."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if not isinstance(a, np.ndarray) or not isinstance(b, np.ndarray):
        return a == b if not isinstance(b, np.ndarray) else False
    return a.shape == b.shape and np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def _attribute(mesh: bpy.types.Mesh, name: str, field_name: str, width: int, dtype) -> np.ndarray | None:
    attribute = mesh.attributes.get(name)
    if attribute is None:
        return None
    values = np.empty(len(attribute.data) * width, dtype)
    attribute.data.foreach_get(field_name, values)
    return values.reshape(-1, width) if width > 1 else values


def read_mesh(mesh: bpy.types.Mesh) -> MeshArrays:
    """The arrays of ``mesh`` every stream needs (attribute arrays are
    read directly: far faster than per-element properties)."""
    positions = _attribute(mesh, "position", "vector", 3, np.float32)
    corner_verts = _attribute(mesh, ".corner_vert", "value", 1, np.int32)
    if corner_verts is None:
        corner_verts = np.empty(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", corner_verts)
    normals = np.empty(len(mesh.loops) * 3, np.float32)
    mesh.corner_normals.foreach_get("vector", normals)
    starts = np.empty(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    sizes = np.diff(np.append(starts, len(mesh.loops))).astype(np.int32)
    sharp = _attribute(mesh, "sharp_face", "value", 1, bool)
    smooth = ~sharp if sharp is not None and len(sharp) == len(starts) else np.ones(len(starts), bool)
    materials = _attribute(mesh, "material_index", "value", 1, np.int32)
    if materials is None or len(materials) != len(starts):
        materials = np.zeros(len(starts), np.int32)
    triangles = np.empty(len(mesh.loop_triangles) * 3, np.int32)
    mesh.loop_triangles.foreach_get("loops", triangles)
    faces = np.empty(len(mesh.loop_triangles), np.int32)
    mesh.loop_triangle_polygons.foreach_get("value", faces)
    return MeshArrays(positions if positions is not None else np.zeros((0, 3), np.float32), corner_verts,
                      normals.reshape(-1, 3), starts, sizes, smooth, materials, triangles.reshape(-1, 3), faces)


def read_extras(mesh: bpy.types.Mesh, spec: StreamSpec) -> tuple:
    """The colour (C, 4) and texture coordinates (C, 2) per corner that
    ``spec`` asks for (None where it asks for none)."""
    colours = corner_colours(mesh, spec.colour) if spec.colour is not None else None
    uvs = corner_coordinates(mesh, spec.coordinates) if spec.coordinates is not None else None
    return colours, uvs


def corner_colours(mesh: bpy.types.Mesh, name: str) -> np.ndarray:
    """A colour attribute at every corner, linear (byte colours converted),
    from the point, corner or face domain; zero where the mesh has no such
    attribute, as Cycles reads a missing one."""
    corners = len(mesh.loops)
    attribute = mesh.attributes.get(name or mesh.color_attributes.default_color_name or "")
    if attribute is None or attribute.domain not in ("POINT", "CORNER", "FACE") or "COLOR" not in attribute.data_type:
        return np.zeros((corners, 4), np.float32)
    values = np.empty(len(attribute.data) * 4, np.float32)
    attribute.data.foreach_get("color", values)
    values = values.reshape(-1, 4)
    if attribute.domain == "CORNER":
        return values
    if attribute.domain == "POINT":
        verts = _attribute(mesh, ".corner_vert", "value", 1, np.int32)
        if verts is None:
            verts = np.empty(corners, np.int32)
            mesh.loops.foreach_get("vertex_index", verts)
        return values[verts]
    starts = np.empty(len(mesh.polygons), np.int32)
    mesh.polygons.foreach_get("loop_start", starts)
    return values[np.repeat(np.arange(len(starts)), np.diff(np.append(starts, corners)))]


def corner_coordinates(mesh: bpy.types.Mesh, coordinates: Coordinates) -> np.ndarray:
    """Texture coordinates (x, y) at every corner: a UV map (by name, or
    the one Blender renders), the generated coordinates (positions in the
    mesh's texture space, as Cycles maps them) or object coordinates;
    zero where the mesh lacks the UV map."""
    corners = len(mesh.loops)
    if coordinates[0] == "UV":
        layers = mesh.uv_layers
        layer = layers.get(coordinates[1]) if coordinates[1] else next((l for l in layers if l.active_render), None)
        values = _attribute(mesh, layer.name, "vector", 2, np.float32) if layer is not None else None
        return values if values is not None and len(values) == corners else np.zeros((corners, 2), np.float32)
    positions = _attribute(mesh, "position", "vector", 3, np.float64)
    verts = np.empty(corners, np.int32)
    mesh.loops.foreach_get("vertex_index", verts)
    points = positions[verts] if positions is not None else np.zeros((corners, 3))
    if coordinates[0] == "GENERATED":
        location, size = np.array(mesh.texspace_location, float), np.array(mesh.texspace_size, float)
        scale = np.divide(0.5, size, out=np.zeros(3), where=size != 0.0)
        points = (points - location) * scale + 0.5
    return np.ascontiguousarray(points[:, :2], np.float32)


def bounds(positions: np.ndarray) -> np.ndarray | None:
    """The bounding box (2, 3) of ``positions``, None where any is not finite."""
    if not len(positions) or not np.isfinite(positions).all():
        return None
    return np.stack([positions.min(axis=0), positions.max(axis=0)]).astype(float)


def upload(data: Stream) -> Uploaded:
    """``data`` as a vertex buffer, an index buffer and a batch."""
    triangles = len(data.indices)
    if data.vertex_count == 0 or triangles == 0:
        return Uploaded(None, {}, 0, 0)
    vertex_format = gpu.types.GPUVertFormat()
    for name, values in data.attributes.items():
        vertex_format.attr_add(id=name, comp_type="F32", len=values.shape[1], fetch_mode="FLOAT")
    buffer = gpu.types.GPUVertBuf(vertex_format, data.vertex_count)
    for name, values in data.attributes.items():
        buffer.attr_fill(name, np.ascontiguousarray(values, np.float32))
    indices = gpu.types.GPUIndexBuf(type="TRIS", seq=np.ascontiguousarray(data.indices, np.int32))
    ranges = {slot: (3 * first, 3 * count) for slot, (first, count) in data.ranges.items()}
    return Uploaded(gpu.types.GPUBatch(type="TRIS", buf=buffer, elem=indices), ranges, data.vertex_count, triangles)

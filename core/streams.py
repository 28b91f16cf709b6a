"""A mesh as the vertex streams a rasteriser draws (NumPy only).

GL draws vertices, each lit once however many triangles share it: a
vertex here is a face corner with everything the program reads of it
(position, normal, colour, texture coordinate), and corners equal in all
of them are one vertex, indexed by the triangles (Blender's loop
triangles, so the triangles are those Cycles renders).

* PIXEL: the corner's own (split) normal on smooth faces; on a flat face
  each triangle's own normal, as Cycles shades a flat face.
* SMOOTH (GL_SMOOTH): the corner's own normal, GL's split vertices.
* FLAT (GL_FLAT): every corner of a face carries what the face's last
  corner lights with (its position, normal and colour), so each triangle,
  whichever of its vertices provokes, takes the colour of its face's last
  corner: for triangles, quads and n-gons alike.

Triangles are sorted by material slot (Blender clamps an index past the
last slot to it), each slot one range of the index buffer.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .lighting import SHADE_MODELS, ShadeModel
from .raster import COLOUR, LIGHT_COLOUR, LIGHT_NORMAL, LIGHT_POSITION, NORMAL, POSITION, UV


@dataclass
class MeshArrays:
    """A mesh in object space: vertex positions (V, 3); per corner its
    vertex (C,), normal (C, 3), and optionally colour (C, 4) and texture
    coordinate (C, 2); per face its first corner and corner count (F,),
    whether it is smooth and its material index (F,); and its loop
    triangles as corners (T, 3) with their faces (T,)."""

    positions: np.ndarray
    corner_verts: np.ndarray
    corner_normals: np.ndarray
    face_starts: np.ndarray
    face_sizes: np.ndarray
    face_smooth: np.ndarray
    face_materials: np.ndarray
    triangles: np.ndarray
    triangle_faces: np.ndarray
    colours: np.ndarray | None = None
    uvs: np.ndarray | None = None

    def face_of_corner(self) -> np.ndarray:
        return np.repeat(np.arange(len(self.face_sizes)), self.face_sizes)

    def last_corner(self) -> np.ndarray:
        """Each corner's face's last corner (GL_FLAT's provoking vertex)."""
        return (self.face_starts + self.face_sizes - 1)[self.face_of_corner()]


@dataclass
class Stream:
    """Vertex attributes (name -> (N, k) float32), triangles as indices
    (T, 3) uint32 sorted by slot, and each slot's range of triangles."""

    attributes: dict[str, np.ndarray]
    indices: np.ndarray
    ranges: dict[int, tuple[int, int]] = field(default_factory=dict)  # slot -> (first triangle, count)

    @property
    def vertex_count(self) -> int:
        return len(next(iter(self.attributes.values()))) if self.attributes else 0


def stream(mesh: MeshArrays, shade_model: ShadeModel, slots: int) -> Stream:
    """The vertex stream of ``mesh`` for ``shade_model``, its triangles
    grouped by the ``slots`` material slots (at least one)."""
    if shade_model not in SHADE_MODELS:
        raise ValueError(f"unknown shade model {shade_model!r}")
    triangles = np.asarray(mesh.triangles, np.int64).reshape(-1, 3)
    positions = np.asarray(mesh.positions, np.float32).reshape(-1, 3)
    corner_verts = np.asarray(mesh.corner_verts, np.int64)
    finite = np.isfinite(positions[corner_verts[triangles]]).all(axis=(1, 2))  # a NaN corner draws nothing
    faces = np.asarray(mesh.triangle_faces, np.int64)[finite]
    triangles = triangles[finite]
    slot = np.minimum(np.asarray(mesh.face_materials, np.int64)[faces], max(slots, 1) - 1).clip(0)
    order = np.argsort(slot, kind="stable")
    triangles, faces, slot = triangles[order], faces[order], slot[order]
    ranges = {}
    for number in np.unique(slot):
        where = np.nonzero(slot == number)[0]
        ranges[int(number)] = (int(where[0]), len(where))
    if shade_model == "FLAT":
        attributes = _flat_attributes(mesh, positions, corner_verts)
        return Stream(attributes, triangles.astype(np.uint32), ranges)
    corners = triangles.reshape(-1)
    normals = np.asarray(mesh.corner_normals, np.float32).reshape(-1, 3)[corners]
    if shade_model == "PIXEL":
        flat = ~np.asarray(mesh.face_smooth, bool)[faces]
        if flat.any():
            normals = normals.reshape(-1, 3, 3)
            normals[flat] = _triangle_normals(positions[corner_verts[triangles[flat]]])[:, None, :]
            normals = normals.reshape(-1, 3)
    columns = [("normal", normals)]
    if mesh.colours is not None:
        columns.append(("colour", np.asarray(mesh.colours, np.float32).reshape(-1, 4)[corners]))
    if mesh.uvs is not None:
        columns.append(("uv", np.asarray(mesh.uvs, np.float32).reshape(-1, 2)[corners]))
    vertex = corner_verts[corners]
    rows, inverse = unique_corners(vertex, np.concatenate([c for _n, c in columns], axis=1))
    attributes = {POSITION: positions[vertex[rows]]}
    names = {"normal": NORMAL, "colour": COLOUR, "uv": UV}
    for name, column in columns:
        attributes[names[name]] = np.ascontiguousarray(column[rows])
    return Stream(attributes, inverse.reshape(-1, 3).astype(np.uint32), ranges)


def _flat_attributes(mesh: MeshArrays, positions: np.ndarray, corner_verts: np.ndarray) -> dict[str, np.ndarray]:
    """One vertex per corner, each with its face's last corner's lighting."""
    last = mesh.last_corner()
    normals = np.asarray(mesh.corner_normals, np.float32).reshape(-1, 3)
    attributes = {POSITION: positions[corner_verts], LIGHT_POSITION: positions[corner_verts[last]],
                  LIGHT_NORMAL: np.ascontiguousarray(normals[last])}
    if mesh.colours is not None:
        attributes[LIGHT_COLOUR] = np.ascontiguousarray(np.asarray(mesh.colours, np.float32).reshape(-1, 4)[last])
    if mesh.uvs is not None:
        attributes[UV] = np.ascontiguousarray(np.asarray(mesh.uvs, np.float32).reshape(-1, 2))
    return attributes


def _triangle_normals(corners: np.ndarray) -> np.ndarray:
    """Unit normals (T, 3) of triangles (T, 3, 3) by their winding; zero
    for a degenerate one."""
    corners = np.asarray(corners, np.float64)
    normal = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    length = np.linalg.norm(normal, axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(length > 0.0, normal / np.where(length > 0.0, length, 1.0), 0.0).astype(np.float32)


def unique_corners(vertex: np.ndarray, data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corners that are one vertex: same ``vertex`` index and bitwise the
    same ``data`` row.  Returns a representative corner of each vertex and
    each corner's vertex number.  Most corners equal their vertex's first
    corner (a smooth, unsplit mesh): only the others are sorted."""
    count = len(vertex)
    if count == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    data = np.ascontiguousarray(data, np.float32)
    bits = data.view(np.uint32)
    first = np.full(int(vertex.max()) + 1, -1, np.int64)
    rows = np.arange(count)
    first[vertex[::-1]] = rows[::-1]
    candidate = first[vertex]
    same = np.all(bits == bits[candidate], axis=1)
    if not same.all():
        rest = np.nonzero(~same)[0]
        keys = np.concatenate([vertex[rest, None].astype(np.uint32), bits[rest]], axis=1)
        keys = np.ascontiguousarray(keys).view(np.dtype((np.void, keys.shape[1] * 4))).ravel()
        _unique, index, inverse = np.unique(keys, return_index=True, return_inverse=True)
        candidate[rest] = rest[index][inverse.ravel()]
    representatives, numbers = np.unique(candidate, return_inverse=True)
    return representatives, numbers.ravel()

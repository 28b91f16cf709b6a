"""The check's own rasterisation: which triangles may show at each pixel
centre, by GL's rules, from the check's own geometry (tests and tools only).

A rasteriser decides a pixel whose centre lies on an edge, a crease or a
vertex by its fill rule, after snapping the vertices to its sub-pixel
grid (llvmpipe: 1/256 pixel), and the depth test decides two surfaces at
nearly one depth by the float32 depth buffer.  No reference can say which
of two faces such a pixel shows without being that rasteriser; this one
says which faces it *may* show.  Every pixel gets its candidate
*fragments*: each triangle whose screen-space footprint reaches within
``MARGIN`` pixels of the centre and whose depth there is within the depth
test's precision of the nearest triangle that surely covers it.  A pixel
with one candidate is an interior pixel; one with several is compared with
each (``engine_check``), so it is never a failure for the rasteriser's
choice and never left out.

Each fragment carries the ray's perspective-correct barycentric weights
over its triangle (slightly outside it for a fragment beyond an edge: the
values GL's plane equations give there) and its distance along the ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

import oracle
from oracle import vertex as vertex_oracle

#: How far (pixels) a pixel centre may lie outside a triangle's edge and
#: still be drawn with it, or inside it and not: the rasteriser's sub-pixel
#: snapping (1/256 pixel in llvmpipe, 1/2 of that per axis) with room for
#: float32 vertex transforms, and Cycles' sample (within 0.007 pixel of the
#: centre with a 0.01 box filter).
MARGIN = 1.0 / 64.0
#: Two surfaces nearer in depth than this many steps of a float32 depth
#: buffer (GL's window depth in [0, 1]: its steps grow with the square of
#: the distance over the near clip distance), or than this relative
#: distance, are both candidates: the depth test's ordering of (nearly)
#: coincident faces is the draw order's and the buffer's rounding.
DEPTH_STEPS = 8
DEPTH_TOLERANCE = 1e-5
#: Pairs of (pixel, triangle) intersected at once (memory).
CHUNK = 1 << 20


@dataclass
class Fragments:
    """Candidate fragments, sorted by pixel: ``pixel`` (F,) flat index, row 0
    at the top; ``triangle`` (F,); ``weights`` (F, 3); ``t`` (F,) distance
    along the pixel's ray; ``sure`` (F,) the centre lies more than
    ``MARGIN`` inside it."""

    pixel: np.ndarray
    triangle: np.ndarray
    weights: np.ndarray
    t: np.ndarray
    sure: np.ndarray
    origins: np.ndarray  # (H*W, 3) the rays through the pixel centres
    dirs: np.ndarray

    def count(self, pixels: int) -> np.ndarray:
        """Candidates per pixel (pixels,)."""
        return np.bincount(self.pixel, minlength=pixels)

    def position(self) -> np.ndarray:
        return self.origins[self.pixel] + self.dirs[self.pixel] * self.t[:, None]


def _homogeneous(camera: oracle.Camera, points: np.ndarray) -> np.ndarray:
    """World points (..., 3) as homogeneous pixel coordinates (..., 3): x
    right, y down from the top-left corner, w the depth (1 orthographic)."""
    m = np.asarray(camera.matrix, float)
    tr, _br, bl, tl = (np.asarray(c, float) for c in camera.frame)
    local = (points - m[:3, 3]) @ m[:3, :3]
    x, y = local[..., 0], local[..., 1]
    if camera.orthographic:
        w = np.ones_like(x)
        plane = 1.0
    else:
        w = -local[..., 2]
        plane = -tl[2]
    sx = camera.width / (tr[0] - tl[0])
    sy = camera.height / (tl[1] - bl[1])
    return np.stack([(x * plane - tl[0] * w) * sx, (tl[1] * w - y * plane) * sy, w], axis=-1)


def _depth(camera: oracle.Camera, points: np.ndarray) -> np.ndarray:
    m = np.asarray(camera.matrix, float)
    return -((points - m[:3, 3]) @ m[:3, 2])


def _boxes(camera: oracle.Camera, tris: np.ndarray, h: np.ndarray, depth: np.ndarray, near: float, far: float,
           margin: float) -> np.ndarray:
    """Each triangle's box of pixels (x0, x1, y0, y1, inclusive) whose
    centres lie within ``margin`` of the part of it between the clip
    planes; empty (x0 > x1) for one wholly outside the view.  ``h`` are the
    corners' homogeneous pixel coordinates, ``depth`` their depths."""
    lo, hi = near * (1.0 - 1e-6), far * (1.0 + 1e-6)
    inside = (depth >= lo) & (depth <= hi)
    with np.errstate(divide="ignore", invalid="ignore"):
        px, py = h[..., 0] / h[..., 2], h[..., 1] / h[..., 2]
    x0, x1 = np.where(inside, px, np.inf).min(axis=1), np.where(inside, px, -np.inf).max(axis=1)
    y0, y1 = np.where(inside, py, np.inf).min(axis=1), np.where(inside, py, -np.inf).max(axis=1)
    crossing = np.nonzero(~inside.all(axis=1) & ((depth >= lo).any(axis=1)) & ((depth <= hi).any(axis=1)))[0]
    if len(crossing):  # the corners where its edges cross a clip plane bound it too
        t, d = tris[crossing], depth[crossing]
        for a, b in ((0, 1), (1, 2), (2, 0)):
            for plane in (lo, hi):
                with np.errstate(divide="ignore", invalid="ignore"):
                    s = (plane - d[:, a]) / (d[:, b] - d[:, a])
                crosses = (s > 0.0) & (s < 1.0)
                s = np.where(crosses, s, 0.0)
                q = _homogeneous(camera, t[:, a] + s[:, None] * (t[:, b] - t[:, a]))
                with np.errstate(divide="ignore", invalid="ignore"):
                    qx, qy = q[:, 0] / q[:, 2], q[:, 1] / q[:, 2]
                x0[crossing] = np.where(crosses, np.minimum(x0[crossing], qx), x0[crossing])
                x1[crossing] = np.where(crosses, np.maximum(x1[crossing], qx), x1[crossing])
                y0[crossing] = np.where(crosses, np.minimum(y0[crossing], qy), y0[crossing])
                y1[crossing] = np.where(crosses, np.maximum(y1[crossing], qy), y1[crossing])
    # Pixel x's centre is x + 0.5: within margin of [x0, x1] for these x.
    boxes = np.stack([np.ceil(x0 - 0.5 - margin), np.floor(x1 - 0.5 + margin),
                      np.ceil(y0 - 0.5 - margin), np.floor(y1 - 0.5 + margin)], axis=1)
    boxes = np.nan_to_num(boxes, nan=1e9, posinf=1e9, neginf=-1e9)
    boxes[:, 0] = np.maximum(boxes[:, 0], 0)
    boxes[:, 1] = np.minimum(boxes[:, 1], camera.width - 1)
    boxes[:, 2] = np.maximum(boxes[:, 2], 0)
    boxes[:, 3] = np.minimum(boxes[:, 3], camera.height - 1)
    return boxes.astype(np.int64)


def rasterise(tris: np.ndarray, camera: oracle.Camera, near: float, far: float, margin: float = MARGIN) -> Fragments:
    """Every pixel's candidate fragments among world triangles ``tris``
    (T, 3, 3) under ``camera``, drawn between the clip distances ``near``
    and ``far``.

    In homogeneous pixel coordinates (x, y, w) each edge is a line l = P_j x
    P_k, and at a pixel p = (x, y, 1) the edge functions l_i . p are the
    perspective-correct barycentric weights times one common factor (GL's
    interpolation), and |l_i . p| / |l_i[:2]| the pixel's distance from
    the edge: no ray is cast."""
    tris = np.asarray(tris, float)
    origins, dirs = oracle.camera_rays(camera)
    empty = Fragments(np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool),
                      origins, dirs)
    if not len(tris):
        return empty
    h = _homogeneous(camera, tris)  # (T, 3, 3)
    depth = _depth(camera, tris)  # (T, 3)
    boxes = _boxes(camera, tris, h, depth, near, far, margin)
    nx = np.maximum(boxes[:, 1] - boxes[:, 0] + 1, 0)
    ny = np.maximum(boxes[:, 3] - boxes[:, 2] + 1, 0)
    areas = nx * ny
    keep = np.nonzero(areas > 0)[0]
    lines = np.stack([np.cross(h[:, 1], h[:, 2]), np.cross(h[:, 2], h[:, 0]), np.cross(h[:, 0], h[:, 1])], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        reach = 1.0 / np.linalg.norm(lines[..., :2], axis=-1)  # (T, 3): pixels per unit of edge function
    parts = []
    ends = np.cumsum(areas[keep])
    start = 0
    while start < len(keep):
        stop = int(np.searchsorted(ends, (ends[start - 1] if start else 0) + CHUNK, side="right"))
        stop = max(stop, start + 1)
        chunk = keep[start:stop]
        start = stop
        count = areas[chunk]
        triangle = np.repeat(chunk, count)
        local = np.arange(len(triangle)) - np.repeat(np.cumsum(count) - count, count)
        width = nx[triangle]
        px = boxes[triangle, 0] + local % width
        py = boxes[triangle, 2] + local // width
        l = lines[triangle]  # (n, 3 edges, 3)
        edge = l[..., 0] * (px + 0.5)[:, None] + l[..., 1] * (py + 0.5)[:, None] + l[..., 2]
        total = edge.sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            weights = edge / total[:, None]
        distance = np.abs(edge) * reach[triangle]
        signed = np.where(weights >= 0.0, distance, -distance)
        inner = np.where(np.isfinite(signed).all(axis=1), signed.min(axis=1), -np.inf)
        at = np.einsum("nk,nk->n", weights, depth[triangle])
        in_clip = (at >= near * (1.0 - 1e-6)) & (at <= far * (1.0 + 1e-6))
        ok = (total != 0.0) & np.isfinite(at) & in_clip & (inner >= -margin)
        sure = ok & (inner > margin) & (at >= near * (1.0 + 1e-5)) & (at <= far * (1.0 - 1e-5))
        parts.append(((py * camera.width + px)[ok], triangle[ok], weights[ok], at[ok], sure[ok]))
    if not parts:
        return empty
    pixel, triangle, weights, at, sure = (np.concatenate(a) for a in zip(*parts))
    # Keep, per pixel, the fragments not behind the nearest sure one.
    nearest = np.full(len(origins), np.inf)
    np.minimum.at(nearest, pixel[sure], at[sure])
    front = at <= nearest[pixel] + depth_tolerance(nearest[pixel], near, far, camera.orthographic)
    order = np.argsort(pixel[front], kind="stable")
    select = np.nonzero(front)[0][order]
    pixel, triangle, weights = pixel[select], triangle[select], weights[select]
    points = np.einsum("nk,nkc->nc", weights, tris[triangle])
    t = np.einsum("nc,nc->n", points - origins[pixel], dirs[pixel])
    return Fragments(pixel, triangle, weights, t, sure[select], origins, dirs)


def depth_tolerance(depth: np.ndarray, near: float, far: float, orthographic: bool) -> np.ndarray:
    """How far behind ``depth`` another surface may lie and still win GL's
    depth test there (``DEPTH_STEPS``, ``DEPTH_TOLERANCE``)."""
    step = DEPTH_STEPS * 2.0 ** -24
    with np.errstate(invalid="ignore", over="ignore"):
        if orthographic:  # window depth is linear in distance
            buffer = np.full_like(depth, step * (far - near))
        else:  # z = f (d - n) / ((f - n) d): dz/dd = f n / ((f - n) d^2)
            buffer = step * depth * depth * (far - near) / (far * near)
        return np.where(np.isfinite(depth), buffer + DEPTH_TOLERANCE * depth + 1e-12, np.inf)


def surface(mesh: oracle.Mesh, fragments: Fragments) -> oracle.Surface:
    """The oracle's surface at each fragment (as ``oracle.cast_camera_rays``
    gives one per pixel): position, interpolated normal, backfacing,
    material, current colour, triangle and weights."""
    tri = fragments.triangle
    weights = fragments.weights
    dirs = fragments.dirs[fragments.pixel]
    position = fragments.position()
    normal = oracle.normalize(np.einsum("nk,nkc->nc", weights, np.asarray(mesh.normals, float)[tri]))
    t = np.asarray(mesh.triangles, float)[tri]
    geometric = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) * np.asarray(mesh.winding, float)[tri, None]
    backfacing = np.einsum("ij,ij->i", geometric, dirs) > 0.0
    colour = None
    if mesh.colours is not None:
        colour = np.einsum("nk,nkc->nc", weights, np.asarray(mesh.colours, float)[tri])
    return oracle.Surface(hit=np.ones(len(tri), bool), position=position, normal=normal, backfacing=backfacing,
                          material_index=np.asarray(mesh.material_index)[tri], triangle=tri, weights=weights,
                          colour=colour)


#: A point farther than this from every candidate face (relative to its
#: distance from the origin, and at least this in absolute terms) lies on
#: none of them.
ON_FACE = 1e-4


def locate(mesh: oracle.Mesh, fragments: Fragments, points: np.ndarray, wanted: np.ndarray,
           slack: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
    """Where each pixel's point (N, 3; a renderer's shading point) lies on
    the check's own geometry, for the ``wanted`` pixels (N,): the candidate
    face nearest it (N,; -1 where none is within ``ON_FACE``), the point's
    barycentric weights on that face (N, 3), the face's interpolated unit
    normal (N, 3: GL's, each corner's own normal interpolated) and whether
    the face is seen from behind (N,).  ``slack`` (N,) widens each point's
    tolerance by what the film may have moved it (EEVEE's half floats)."""
    count = len(points)
    keep = wanted[fragments.pixel]
    pixel, triangle = fragments.pixel[keep], fragments.triangle[keep]
    tris = np.asarray(mesh.triangles, float)[triangle]
    p = points[pixel]
    e1, e2 = tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    cross = np.cross(e1, e2)
    size = np.linalg.norm(cross, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        plane = np.abs(np.einsum("ij,ij->i", p - tris[:, 0], cross)) / size
    weights = vertex_oracle.barycentric(tris, p)
    beyond = np.maximum(-weights.min(axis=1), 0.0) * np.sqrt(size)  # roughly, how far past an edge
    score = np.nan_to_num(plane + beyond, nan=np.inf)
    order = np.lexsort((score, pixel))
    first = np.ones(len(order), bool)
    first[1:] = pixel[order][1:] != pixel[order][:-1]
    best = order[first]
    found = np.full(count, -1)
    found_weights = np.zeros((count, 3))
    limit = ON_FACE * (1.0 + np.linalg.norm(p[best], axis=-1))
    if slack is not None:
        limit = limit + 4.0 * slack[pixel[best]]
    ok = best[score[best] <= limit]
    found[pixel[ok]] = triangle[ok]
    found_weights[pixel[ok]] = weights[ok]
    normal = np.zeros((count, 3))
    backfacing = np.zeros(count, bool)
    at = np.nonzero(found >= 0)[0]
    if len(at):
        tri = found[at]
        normal[at] = oracle.normalize(np.einsum("nk,nkc->nc", found_weights[at], np.asarray(mesh.normals, float)[tri]))
        t = np.asarray(mesh.triangles, float)[tri]
        geometric = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) * np.asarray(mesh.winding, float)[tri, None]
        backfacing[at] = np.einsum("ij,ij->i", geometric, fragments.dirs[at]) > 0.0
    return found, found_weights, normal, backfacing


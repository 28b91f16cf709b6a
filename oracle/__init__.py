"""Float64 reference renderer for fixed-function lighting (NumPy only).

It knows nothing of Blender, of the node trees or of the lighting plan
every backend is emitted from (``core.plan``): it takes plain arrays and
the parameters of ``core.lighting`` (read by attribute) and evaluates the
OpenGL 2.1 lighting equation (section 2.14.1) per pixel, written out here
on its own, so that it checks the add-on rather than repeats it.  Not
shipped: the extension's zip leaves this folder out.

``shade`` lights given surface points; ``cast_camera_rays`` finds those
points for a pinhole or orthographic camera (rays through pixel centres,
Moller-Trumbore triangle hits, barycentric normal interpolation); ``render``
does both.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Callable, Sequence

import numpy as np

#: The floor of the attenuation denominator: the add-on's documented safe
#: value for kc + kl d + kq d^2 = 0 (GL divides by zero there).
ATTENUATION_FLOOR = 1e-6

#: Pixels whose n.l or spot cosine lies this close to a switching point are
#: reported as *ambiguous*: float32 and float64 may legitimately fall on
#: different sides there, so comparisons count them apart.
DECISION_MARGIN = 1e-5


def normalize(v: np.ndarray) -> np.ndarray:
    """Unit vectors; zero vectors stay zero."""
    v = np.asarray(v, float)
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0.0, v / np.where(n > 0.0, n, 1.0), 0.0)


def light_frame(light, camera_matrix: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """World-space position and unit +Z axis of a light.  A CAMERA-space light
    has its matrix read in the camera's frame (GL's identity-modelview light)."""
    m = np.asarray(light.matrix, float)
    if light.space == "CAMERA" and camera_matrix is not None:
        m = np.asarray(camera_matrix, float) @ m
    return m[:3, 3].copy(), normalize(m[:3, 2])


@dataclass
class Camera:
    """``matrix``: 4x4 camera-to-world; ``frame``: the four view-frame corners
    in camera space (top-right, bottom-right, bottom-left, top-left), as
    Blender's ``Camera.view_frame`` gives them."""

    matrix: np.ndarray
    frame: np.ndarray
    width: int
    height: int
    orthographic: bool = False


@dataclass
class Mesh:
    """World-space triangles (T, 3, 3), their corner normals (T, 3, 3, world
    space, any length), the sign making winding agree with the object's
    orientation (T,), a material index per triangle (T,), and optionally a
    current colour (glColor) per corner (T, 3, 3), interpolated like the
    normals."""

    triangles: np.ndarray
    normals: np.ndarray
    winding: np.ndarray
    material_index: np.ndarray
    colours: np.ndarray | None = None
    alphas: np.ndarray | None = None  # (T, 3) the current colour's alpha per corner, if the mesh has one


@dataclass
class Surface:
    """What a camera ray hit, per pixel (flattened, row 0 at the top)."""

    hit: np.ndarray          # (N,) bool
    position: np.ndarray     # (N, 3)
    normal: np.ndarray       # (N, 3) interpolated front normal, unit length
    backfacing: np.ndarray   # (N,) bool
    material_index: np.ndarray  # (N,) int, -1 where nothing was hit
    triangle: np.ndarray | None = None  # (N,) the hit triangle, -1 where none (from ray casting)
    weights: np.ndarray | None = None   # (N, 3) barycentric weights of its corners (from ray casting)
    colour: np.ndarray | None = None  # (N, 3) interpolated current colour, if the mesh has one
    alpha: np.ndarray | None = None  # (N,) interpolated current colour's alpha, if the mesh has one


@dataclass
class Shading:
    colour: np.ndarray       # (N, 3)
    ambiguous: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))


def unit_range(values) -> np.ndarray:
    """Values clamped to [0, 1] as the generated trees clamp a colour or a
    texture (Vector Math minimum then maximum): a NaN becomes 1."""
    values = np.asarray(values, float)
    return np.where(np.isnan(values), 1.0, np.clip(values, 0.0, 1.0))


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.sum(a * b, axis=-1)


def _power(base: np.ndarray, exponent: float) -> np.ndarray:
    """``base ** exponent`` for base >= 0 with 0^0 = 1 (C's powf)."""
    with np.errstate(over="ignore", under="ignore", divide="ignore"):
        return np.power(base, exponent)


def shade(position: np.ndarray, normal: np.ndarray, backfacing: np.ndarray,
          material, lights: Sequence,
          scene, camera_matrix: np.ndarray,
          colour: np.ndarray | None = None, texture: np.ndarray | None = None) -> Shading:
    """Colour of surface points lit by ``lights``.

    ``normal`` is the front-face normal; one-sided lighting uses it on back
    faces too, two-sided lighting flips it there (as GL does).  ``colour``
    (N, 3) is the current colour (glColor) at each point, which replaces
    the material colours ``material.color_material`` names; ``texture``
    (N, 4) is the texture's colour and alpha there, combined with the lit
    colour by ``material.texture_mode`` (both clamped to [0, 1] first, the
    range GL gives them; a NaN reads as 1, as in the trees)."""
    primary, secondary, ambiguous = light_terms(position, normal, backfacing, material, lights, scene,
                                                camera_matrix, colour)
    result = texture_environment(primary, secondary, material.texture_mode, texture, scene)
    return Shading(colour=fog(result, position, scene, camera_matrix), ambiguous=ambiguous)


def passes_alpha_test(material, alpha=None):
    """Whether ``material``'s fragments pass GL's alpha test (GL 2.1 section
    4.1.4): the fragment's alpha (``alpha``, per point; the material's
    diffuse alpha where not given) against the reference, both clamped to
    [0, 1] (a NaN alpha reads 1, a NaN reference 0).  A material without a
    test, or with ALWAYS, passes.  A bool, or with ``alpha`` an array."""
    function = getattr(material, "alpha_test", "NONE")
    if alpha is None:
        alpha = float(getattr(material, "alpha", 1.0))
        alpha = 1.0 if not np.isfinite(alpha) else min(max(alpha, 0.0), 1.0)
    else:
        alpha = unit_range(alpha)
    reference = float(getattr(material, "alpha_reference", 0.0))
    reference = 0.0 if not np.isfinite(reference) else min(max(reference, 0.0), 1.0)
    outcome = {"NEVER": False, "LESS": alpha < reference, "EQUAL": alpha == reference,
               "LEQUAL": alpha <= reference, "GREATER": alpha > reference, "NOTEQUAL": alpha != reference,
               "GEQUAL": alpha >= reference}.get(function, True)
    return outcome if np.ndim(alpha) == 0 else np.broadcast_to(outcome, np.shape(alpha))


def fragment_alpha(material, current: np.ndarray | None, texture: np.ndarray | None, count: int) -> np.ndarray:
    """The fragment's alpha at ``count`` points (GL 2.1 table 3.22): Af,
    the diffuse alpha (glColor's, ``current``, where GL_COLOR_MATERIAL
    tracks the diffuse colour; the material's otherwise), through the
    texture environment with the texture's alpha At (``texture``, its
    fourth channel; 1 without one): MODULATE and ADD Af At, REPLACE At,
    DECAL Af.  Each clamped to [0, 1], a NaN reading 1."""
    alpha = float(getattr(material, "alpha", 1.0))
    af = np.full(count, 1.0 if not np.isfinite(alpha) else min(max(alpha, 0.0), 1.0))
    if "diffuse" in getattr(material, "tracked", ()) and current is not None:
        af = unit_range(current)
    mode = getattr(material, "texture_mode", "NONE")
    at = np.ones(count) if texture is None else unit_range(np.asarray(texture)[:, 3])
    return {"MODULATE": af * at, "ADD": af * at, "REPLACE": at}.get(mode, af)


def per_point_alpha(material) -> bool:
    """Whether ``material``'s fragment alpha varies over its surface: it
    reads glColor's alpha or the texture's (:func:`fragment_alpha`)."""
    return getattr(material, "alpha_test", "NONE") != "NEVER" and (
        "diffuse" in getattr(material, "tracked", ()) or
        getattr(material, "texture_mode", "NONE") in ("MODULATE", "ADD", "REPLACE"))


def without_discarded(mesh: Mesh, materials: Sequence) -> Mesh:
    """``mesh`` with the triangles of materials whose fragments the alpha
    test discards taken out of ray casting (their corners NaN, so no ray
    hits them and the triangle numbers stay): a ray goes on to what is
    behind, as GL draws it.  The alpha is the material's, the same over
    every fragment."""
    gone = [i for i, m in enumerate(materials) if m is not None and not per_point_alpha(m) and not passes_alpha_test(m)]
    if not gone:
        return mesh
    triangles = np.array(mesh.triangles, float)
    triangles[np.isin(np.asarray(mesh.material_index), gone)] = np.nan
    return Mesh(triangles, mesh.normals, mesh.winding, mesh.material_index, mesh.colours, mesh.alphas)


def fog(colour: np.ndarray, position: np.ndarray, scene, camera_matrix: np.ndarray) -> np.ndarray:
    """GL's fog (GL 2.1 section 3.10) after the colour sum: f C + (1 - f) C_f,
    f = (e - c) / (e - s) (LINEAR; 1 / (e - s) read as 1 where s = e, as
    Mesa does), exp(-d c) (EXP), exp(-(d c)^2) (EXP2), clamped to [0, 1];
    c = |z_eye| (DEPTH) or the distance to the camera (RADIAL).  A scene
    without fog settings (or mode NONE) leaves the colour as it is."""
    mode = getattr(scene, "fog_mode", "NONE")
    if mode not in ("LINEAR", "EXP", "EXP2"):
        return colour
    cam = np.asarray(camera_matrix, float)
    offset = np.asarray(position, float) - cam[:3, 3]
    if getattr(scene, "fog_coordinate", "DEPTH") == "RADIAL":
        c = np.linalg.norm(offset, axis=-1)
    else:
        c = np.abs(_dot(offset, normalize(cam[:3, 2])))
    density = max(float(scene.fog_density), 0.0) if np.isfinite(scene.fog_density) else 1.0
    start = min(max(float(scene.fog_start), -1e30), 1e30) if np.isfinite(scene.fog_start) else 0.0
    end = min(max(float(scene.fog_end), -1e30), 1e30) if np.isfinite(scene.fog_end) else 1.0
    if mode == "LINEAR":
        # start = end: the limit of GL's ramp, a step at the end (the
        # add-on's scale there is 1e30)
        f = (end - c) * (1e30 if end == start else 1.0 / (end - start))
    elif mode == "EXP":
        f = np.exp(-density * c)
    else:
        f = np.exp(-(density * c) ** 2)
    f = np.clip(f, 0.0, 1.0)[:, None]
    return f * np.asarray(colour, float) + (1.0 - f) * np.asarray(scene.fog_color, float)


def light_terms(position: np.ndarray, normal: np.ndarray, backfacing: np.ndarray,
                material, lights: Sequence, scene,
                camera_matrix: np.ndarray, colour: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The lit colour's two sums before any clamping: *primary* (emission,
    ambient and diffuse terms) and *secondary* (the specular terms), as GL
    keeps them apart for GL_SEPARATE_SPECULAR_COLOR; and which points lie
    within ``DECISION_MARGIN`` of a switch (n.l = 0, a spot's cone)."""
    p = np.asarray(position, float)
    n = normalize(normal)
    back = np.asarray(backfacing, bool)
    if scene.two_sided:
        n = np.where(back[:, None], -n, n)
    cam = np.asarray(camera_matrix, float)
    if scene.local_viewer:
        v = normalize(cam[:3, 3] - p)
    else:
        v = np.broadcast_to(normalize(cam[:3, 2]), p.shape)

    # The material's colours per point: its own, or the current colour where tracked.
    current = unit_range(np.asarray(colour, float)[:, :3]) if colour is not None else np.ones(p.shape)
    mat = {term: current if term in material.tracked else np.broadcast_to(getattr(material, term), p.shape)
           for term in ("ambient", "diffuse", "specular", "emission")}
    primary = mat["emission"] + mat["ambient"] * np.asarray(scene.global_ambient, float)
    secondary = np.zeros(p.shape)
    ambiguous = np.zeros(len(p), bool)
    for light in lights:
        lpos, axis = light_frame(light, cam)
        if light.positional:
            to_light = lpos - p
            dist = np.linalg.norm(to_light, axis=-1)
            l = normalize(to_light)
        else:
            dist = np.zeros(len(p))
            l = np.broadcast_to(axis, p.shape)
        factor = np.ones(len(p))
        if light.attenuated:
            den = (light.constant_attenuation + light.linear_attenuation * dist
                   + light.quadratic_attenuation * dist * dist)
            factor = 1.0 / np.maximum(den, ATTENUATION_FLOOR)
        if light.kind == "SPOT":
            cos_angle = _dot(-l, -axis)
            cut = light.spot_cos_cutoff
            inside = cos_angle >= cut
            factor = factor * np.where(inside, _power(np.maximum(cos_angle, 0.0), light.spot_exponent), 0.0)
            ambiguous |= np.abs(cos_angle - cut) < DECISION_MARGIN
        ndl = _dot(n, l)
        ambiguous |= np.abs(ndl) < DECISION_MARGIN
        term = mat["ambient"] * np.asarray(light.ambient) + np.maximum(ndl, 0.0)[:, None] * (
            mat["diffuse"] * np.asarray(light.diffuse))
        primary = primary + factor[:, None] * term
        if material.model != "LAMBERT" and (any(light.specular) and (material.specular != (0.0, 0.0, 0.0)
                                                                     or "specular" in material.tracked)):
            if material.model == "PHONG":
                r = 2.0 * ndl[:, None] * n - l
                cos_spec = _dot(r, v)
            else:
                cos_spec = _dot(n, normalize(l + v))
            spec = np.where(ndl > 0.0, _power(np.maximum(cos_spec, 0.0), material.shininess), 0.0)
            secondary = secondary + (factor * spec)[:, None] * (mat["specular"] * np.asarray(light.specular))
    return primary, secondary, ambiguous


def texture_environment(primary: np.ndarray, secondary: np.ndarray, mode: str, texture: np.ndarray | None,
                        scene) -> np.ndarray:
    """The lit colour through GL's texture environment (GL 2.1 table 3.22,
    an RGBA texture; an RGB one is alpha 1) and colour sum (section 3.9).
    The lit colour is clamped before texturing, as GL clamps vertex
    colours; with separate specular the specular sum is added after."""
    clamp = (lambda c: np.clip(c, 0.0, 1.0)) if scene.clamp else (lambda c: c)
    if mode == "NONE" or mode not in ("MODULATE", "REPLACE", "DECAL", "ADD"):
        return clamp(primary + secondary)
    if scene.separate_specular:
        lit, after = clamp(primary), clamp(secondary)
    else:
        lit, after = clamp(primary + secondary), np.zeros_like(primary)
    tex = np.ones((len(lit), 4)) if texture is None else unit_range(texture)
    ct, at = tex[:, :3], tex[:, 3:4]
    if mode == "MODULATE":
        out = lit * ct
    elif mode == "REPLACE":
        out = np.broadcast_to(ct, lit.shape).copy()
    elif mode == "DECAL":
        out = lit * (1.0 - at) + ct * at
    else:  # ADD
        out = clamp(lit + ct)
    return clamp(out + after)


# --------------------------------------------------------------------------
# Ray casting


def camera_rays(camera: Camera, offsets: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Ray origins and unit directions through the pixel centres (row 0 at
    the top), or through ``offsets`` (K, 2) in pixels from each corner."""
    if offsets is None:
        offsets = np.array([[0.5, 0.5]])
    m = np.asarray(camera.matrix, float)
    tr, br, bl, tl = (np.asarray(c, float) for c in camera.frame)
    xs = np.arange(camera.width, dtype=float)
    ys = np.arange(camera.height, dtype=float)
    u = (xs[None, None, :] + offsets[:, 0, None, None]) / camera.width   # (K,1,W)
    w = (ys[None, :, None] + offsets[:, 1, None, None]) / camera.height  # (K,H,1)
    local = (tl + u[..., None] * (tr - tl) + w[..., None] * (bl - tl)).reshape(-1, 3)
    if camera.orthographic:
        origins_local = local.copy()
        origins_local[:, 2] = 0.0
        dirs_local = np.broadcast_to([0.0, 0.0, -1.0], local.shape)
    else:
        origins_local = np.zeros_like(local)
        dirs_local = local
    origins = origins_local @ m[:3, :3].T + m[:3, 3]
    dirs = normalize(dirs_local @ m[:3, :3].T)
    return origins, dirs


def _intersect(o: np.ndarray, d: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray,
               beyond: np.ndarray | None = None):
    """Moller-Trumbore, rays (n) against triangles (k): nearest t (past
    ``beyond``, per ray, where given), its triangle index (into the k
    given, -1 for none) and barycentric u, v."""
    o, d = o[:, None, :], d[:, None, :]
    pvec = np.cross(d, e2[None])
    det = _dot(e1[None], pvec)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = 1.0 / det
        tvec = o - v0[None]
        u = _dot(tvec, pvec) * inv
        qvec = np.cross(tvec, e1[None])
        v = _dot(d, qvec) * inv
        t = _dot(e2[None], qvec) * inv
    ok = (np.abs(det) > 1e-300) & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 1e-9)
    if beyond is not None:
        ok &= t > beyond[:, None]
    t = np.where(ok, t, np.inf)
    idx = np.argmin(t, axis=1)
    rows = np.arange(len(idx))
    tmin = t[rows, idx]
    return tmin, np.where(np.isfinite(tmin), idx, -1), u[rows, idx], v[rows, idx]


def _surface(mesh: Mesh, origins, dirs, best_t, best_tri, best_uv) -> Surface:
    tris = np.asarray(mesh.triangles, float)
    hit = best_tri >= 0
    tri = np.where(hit, best_tri, 0)
    bu, bv = best_uv[:, 0], best_uv[:, 1]
    weights = np.stack([1.0 - bu - bv, bu, bv], axis=-1)
    position = origins + dirs * np.where(hit, best_t, 0.0)[:, None]
    if len(tris) == 0:
        zeros = np.zeros((len(origins), 3))
        return Surface(hit=hit, position=position, normal=zeros, backfacing=np.zeros(len(origins), bool),
                       material_index=np.full(len(origins), -1))
    normal = normalize(np.einsum("nk,nkc->nc", weights, np.asarray(mesh.normals, float)[tri]))
    t = tris[tri]
    geometric = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]) * np.asarray(mesh.winding, float)[tri, None]
    backfacing = (_dot(geometric, dirs) > 0.0) & hit
    material_index = np.where(hit, np.asarray(mesh.material_index)[tri], -1)
    colour = alpha = None
    if mesh.colours is not None:
        colour = np.einsum("nk,nkc->nc", weights, np.asarray(mesh.colours, float)[tri])
    if mesh.alphas is not None:
        alpha = np.einsum("nk,nk->n", weights, np.asarray(mesh.alphas, float)[tri])
    return Surface(hit=hit, position=position, normal=normal, backfacing=backfacing, material_index=material_index,
                   colour=colour, triangle=np.where(hit, tri, -1), weights=weights, alpha=alpha)


TILE = 16
#: Triangles intersected with a tile's rays at once: a tile of a scene of
#: millions of triangles needs gigabytes otherwise.
CHUNK = 4096


def _pixel_boxes(tris: np.ndarray, camera: Camera) -> np.ndarray:
    """Each triangle's pixel bounding box (x0, x1, y0, y1), conservative:
    a triangle reaching behind a perspective camera covers the whole image."""
    m = np.asarray(camera.matrix, float)
    tr, _br, bl, tl = (np.asarray(c, float) for c in camera.frame)
    local = (tris.reshape(-1, 3) - m[:3, 3]) @ m[:3, :3]
    local = local.reshape(-1, 3, 3)
    if camera.orthographic:
        x, y = local[..., 0], local[..., 1]
        behind = np.zeros(len(tris), bool)
    else:
        depth = -local[..., 2]
        behind = (depth <= 1e-9).any(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = -tl[2] / np.where(depth > 1e-9, depth, 1.0)
        x, y = local[..., 0] * scale, local[..., 1] * scale
    px = (x - tl[0]) / (tr[0] - tl[0]) * camera.width
    py = (tl[1] - y) / (tl[1] - bl[1]) * camera.height
    boxes = np.stack([px.min(axis=1) - 1, px.max(axis=1) + 1, py.min(axis=1) - 1, py.max(axis=1) + 1], axis=1)
    boxes[behind] = (-np.inf, np.inf, -np.inf, np.inf)
    return boxes


def cast_camera_rays(mesh: Mesh, camera: Camera, offsets: np.ndarray, beyond: np.ndarray | None = None) -> Surface:
    """Rays through ``offsets`` of every pixel, intersected tile by tile with
    only the triangles whose pixel box overlaps the tile (each past its
    distance in ``beyond``, where given).  The surface is ordered offset,
    row, column."""
    origins, dirs = camera_rays(camera, offsets)
    shape = (len(offsets), camera.height, camera.width)
    count = len(origins)
    best_t, best_tri, best_uv = np.full(count, np.inf), np.full(count, -1), np.zeros((count, 2))
    tris = np.asarray(mesh.triangles, float)
    if len(tris):
        v0, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
        boxes = _pixel_boxes(tris, camera)
        index = np.arange(count).reshape(shape)
        for y0 in range(0, camera.height, TILE):
            for x0 in range(0, camera.width, TILE):
                cand = np.nonzero((boxes[:, 1] >= x0) & (boxes[:, 0] <= x0 + TILE)
                                  & (boxes[:, 3] >= y0) & (boxes[:, 2] <= y0 + TILE))[0]
                if len(cand) == 0:
                    continue
                rays = index[:, y0:y0 + TILE, x0:x0 + TILE].reshape(-1)
                for start in range(0, len(cand), CHUNK):  # bounded memory: rays x CHUNK at a time
                    part = cand[start:start + CHUNK]
                    t, idx, u, v = _intersect(origins[rays], dirs[rays], v0[part], e1[part], e2[part],
                                              None if beyond is None else beyond[rays])
                    nearer = t < best_t[rays]
                    at = rays[nearer]
                    best_t[at], best_uv[at, 0], best_uv[at, 1] = t[nearer], u[nearer], v[nearer]
                    best_tri[at] = part[idx[nearer]]
    return _surface(mesh, origins, dirs, best_t, best_tri, best_uv)


#: How many discarded surfaces one ray goes past, at most.
DISCARD_LAYERS = 64


def cast_past_discarded(mesh: Mesh, camera: Camera, offsets: np.ndarray, materials: Sequence,
                        texture_at: Callable[[Surface], np.ndarray | None] | None = None,
                        beyond: np.ndarray | None = None) -> Surface:
    """The camera rays' surface, each ray going on past every fragment the
    alpha test discards (:func:`fragment_alpha`, per point: glColor's alpha
    interpolated, the texture's from ``texture_at``, the (N, 4) texture at
    a surface's points), as GL draws what is behind a discarded fragment;
    each ray from its distance in ``beyond``, where given."""
    surface = cast_camera_rays(mesh, camera, offsets, beyond)
    origins, dirs = camera_rays(camera, offsets)
    tested = [m is not None and getattr(m, "alpha_test", "NONE") not in ("NONE", "ALWAYS") for m in materials]
    if not any(tested):
        return surface
    for _ in range(DISCARD_LAYERS):
        texture = texture_at(surface) if texture_at is not None else None
        failed = np.zeros(len(surface.hit), bool)
        for index, material in enumerate(materials):
            sel = surface.hit & (surface.material_index == index)
            if not tested[index] or not sel.any():
                continue
            alpha = fragment_alpha(material, None if surface.alpha is None else surface.alpha[sel],
                                   None if texture is None else texture[sel], int(sel.sum()))
            failed[np.flatnonzero(sel)[~passes_alpha_test(material, alpha)]] = True
        if not failed.any():
            break
        # past the discarded hit by a relative 1e-7: its distance recomputed
        # from the position would otherwise find the same surface again
        behind = cast_camera_rays(mesh, camera, offsets, np.where(failed, _past(surface, origins, dirs), np.inf))
        surface = _take(surface, behind, failed)
    return surface


def _past(surface: Surface, origins: np.ndarray, dirs: np.ndarray) -> np.ndarray:
    """Each ray's distance just past its hit: by a relative 1e-7, as the
    distance recomputed from the position would find the same surface again."""
    return _dot(surface.position - origins, dirs) / _dot(dirs, dirs) * (1.0 + 1e-7)


#: How many blended surfaces one ray composites, at most.
BLEND_LAYERS = 64


def blend_terms(material, colour: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """GL's blend (GL 2.1 section 4.1.8) of the fragment ``colour`` (n, 3)
    of alpha ``alpha`` (n,) over what is behind it, D, as E + T D: E (n, 3)
    and T (n, 3).  Opaque: C (T 0); Alpha: a C + (1 - a) D; Add: C + D;
    Multiply: C D; Premultiplied: C + (1 - a) D."""
    blend = getattr(material, "blend", "OPAQUE")
    a = alpha[:, None]
    ones = np.ones_like(colour)
    return {"ALPHA": (a * colour, (1.0 - a) * ones), "ADD": (colour, ones),
            "MULTIPLY": (np.zeros_like(colour), colour),
            "PREMULTIPLIED": (colour, (1.0 - a) * ones)}.get(blend, (colour, np.zeros_like(colour)))


def composite(mesh: Mesh, camera: Camera, offsets: np.ndarray, materials: Sequence, lights_per_material: Sequence,
              scene, texture_at: Callable[[Surface], np.ndarray | None] | None = None,
              background: Sequence[float] = (0.0, 0.0, 0.0),
              shade: Callable[[Surface, np.ndarray | None], Shading] | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The colour (N, 3) of every ray as GL draws the surfaces along it back
    to front, opaque ones first: each surface's blend (:func:`blend_terms`)
    over everything behind it, down to the first opaque surface or the
    background; with whether the ray hit anything and whether a pixel is
    ambiguous (N,).  ``shade(surface, texture)``, where given, shades each
    layer in place of :func:`shade_surface` (per-vertex lighting: the
    corners' colours at the hits)."""
    origins, dirs = camera_rays(camera, offsets)
    surface = cast_past_discarded(mesh, camera, offsets, materials, texture_at)
    hit = surface.hit.copy()
    count = len(hit)
    ambiguous = np.zeros(count, bool)
    layers = []
    active = np.ones(count, bool)
    for _ in range(BLEND_LAYERS):
        texture = texture_at(surface) if texture_at is not None else None
        shading = shade(surface, texture) if shade is not None else \
            shade_surface(surface, materials, lights_per_material, scene, camera.matrix, background, texture=texture)
        emitted, through = np.zeros((count, 3)), np.ones((count, 3))
        emitted[active], through[active] = shading.colour[active], 0.0
        ambiguous |= shading.ambiguous & active
        going_on = np.zeros(count, bool)
        for index, material in enumerate(materials):
            sel = active & surface.hit & (surface.material_index == index)
            if material is None or getattr(material, "blend", "OPAQUE") == "OPAQUE" or not sel.any():
                continue
            alpha = fragment_alpha(material, None if surface.alpha is None else surface.alpha[sel],
                                   None if texture is None else texture[sel], int(sel.sum()))
            emitted[sel], through[sel] = blend_terms(material, shading.colour[sel], alpha)
            going_on |= sel
        layers.append((emitted, through))
        if not going_on.any():
            break
        active = going_on
        surface = cast_past_discarded(mesh, camera, offsets, materials, texture_at,
                                      np.where(active, _past(surface, origins, dirs), np.inf))
        surface = replace(surface, hit=surface.hit & active)
        missed = active & ~surface.hit  # the background behind a blended surface
        layers.append((np.where(missed[:, None], np.asarray(background, float), 0.0),
                       np.where(missed[:, None], 0.0, 1.0)))
        active = active & surface.hit
    colour = np.zeros((count, 3))
    for emitted, through in reversed(layers):
        colour = emitted + through * colour
    return colour, hit, ambiguous


def _take(surface: Surface, other: Surface, where: np.ndarray) -> Surface:
    """``surface`` with ``other``'s values where ``where`` is set."""
    values = {}
    for name in surface.__dataclass_fields__:
        mine, theirs = getattr(surface, name), getattr(other, name)
        if mine is None or theirs is None:
            values[name] = mine
            continue
        mask = where.reshape((-1,) + (1,) * (np.ndim(mine) - 1))
        values[name] = np.where(mask, theirs, mine)
    return Surface(**values)


def shade_surface(surface: Surface, materials: Sequence,
                  lights_per_material: Sequence,
                  scene, camera_matrix: np.ndarray,
                  background: Sequence[float] = (0.0, 0.0, 0.0),
                  colour: np.ndarray | None = None, texture: np.ndarray | None = None) -> Shading:
    """Shade every hit pixel with its material; misses get ``background``.
    A material slot of ``None`` (not fixed-function) is left as background
    and marked ambiguous so comparisons skip it.  ``colour`` and
    ``texture`` (per pixel) default to the surface's own colour, if any."""
    current = surface.colour if colour is None else colour
    count = len(surface.hit)
    colour = np.broadcast_to(np.asarray(background, float), (count, 3)).copy()
    ambiguous = np.zeros(count, bool)
    for index, material in enumerate(materials):
        sel = surface.hit & (surface.material_index == index)
        if not sel.any():
            continue
        if material is None:
            ambiguous |= sel
            continue
        result = shade(surface.position[sel], surface.normal[sel], surface.backfacing[sel],
                       material, lights_per_material[index], scene, camera_matrix,
                       colour=None if current is None else current[sel],
                       texture=None if texture is None else texture[sel])
        colour[sel] = result.colour
        ambiguous[sel] = result.ambiguous
    return Shading(colour=colour, ambiguous=ambiguous)


def render(mesh: Mesh, camera: Camera, materials: Sequence,
           lights_per_material: Sequence, scene,
           samples_per_axis: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image (H, W, 3), coverage (H, W) and ambiguity (H, W) masks.

    ``samples_per_axis`` > 1 averages a regular grid of sub-pixel rays: the
    anti-aliased reference for edge error."""
    k = samples_per_axis
    grid = (np.arange(k) + 0.5) / k
    offsets = np.stack(np.meshgrid(grid, grid), axis=-1).reshape(-1, 2)
    if any(getattr(m, "blend", "OPAQUE") != "OPAQUE" for m in materials if m is not None):
        colour, hit, ambiguous = composite(without_discarded(mesh, materials), camera, offsets, materials,
                                           lights_per_material, scene)
        shape = (len(offsets), camera.height, camera.width)
        return (colour.reshape(shape + (3,)).mean(axis=0), hit.reshape(shape).mean(axis=0),
                ambiguous.reshape(shape).any(axis=0))
    surface = cast_past_discarded(without_discarded(mesh, materials), camera, offsets, materials)
    shading = shade_surface(surface, materials, lights_per_material, scene, camera.matrix)
    shape = (len(offsets), camera.height, camera.width)
    image = shading.colour.reshape(shape + (3,)).mean(axis=0)
    coverage = surface.hit.reshape(shape).mean(axis=0)
    ambiguous = shading.ambiguous.reshape(shape).any(axis=0)
    return image, coverage, ambiguous

"""The camera as GL projects: matrices from Blender's view frame (NumPy only).

Blender's ``Camera.view_frame`` gives the four corners of the image in
camera space, with the lens, sensor fit, shift and pixel aspect already in
them; the float64 oracle casts its rays through them.  The projection here
is built from the same corners (``glFrustum`` for a perspective camera,
``glOrtho`` for an orthographic one), so a pixel centre of the raster is
the oracle's ray, and the near and far planes are the camera's clipping.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def projection(frame: Sequence[Sequence[float]] | np.ndarray, orthographic: bool, near: float,
               far: float) -> np.ndarray:
    """The 4x4 projection (row major, GL clip space) of a camera whose view
    frame corners are ``frame`` (top-right, bottom-right, bottom-left,
    top-left, camera space, looking down -Z)."""
    tr, br, _bl, tl = (np.asarray(c, float) for c in frame)
    left, right, bottom, top = tl[0], tr[0], br[1], tr[1]
    near, far = float(near), float(far)
    m = np.zeros((4, 4))
    if orthographic:
        m[0, 0], m[0, 3] = 2.0 / (right - left), -(right + left) / (right - left)
        m[1, 1], m[1, 3] = 2.0 / (top - bottom), -(top + bottom) / (top - bottom)
        m[2, 2], m[2, 3], m[3, 3] = -2.0 / (far - near), -(far + near) / (far - near), 1.0
        return m
    m[2, 2] = -(far + near) / (far - near)
    depth = -tr[2]  # the frame's plane: the corners scale to any other
    m[0, 0], m[0, 2] = 2.0 * depth / (right - left), (right + left) / (right - left)
    m[1, 1], m[1, 2] = 2.0 * depth / (top - bottom), (top + bottom) / (top - bottom)
    m[2, 3], m[3, 2] = -2.0 * far * near / (far - near), -1.0
    return m


def jittered(matrix: np.ndarray, offset: Sequence[float], width: int, height: int) -> np.ndarray:
    """``matrix`` with the image moved by ``offset`` pixels (x right, y
    up): the sample at a pixel's centre plus ``offset`` lands on the pixel
    centre of the raster."""
    shift = np.eye(4)
    shift[0, 3] = -2.0 * float(offset[0]) / width
    shift[1, 3] = -2.0 * float(offset[1]) / height
    return shift @ np.asarray(matrix, float)


def region(matrix: np.ndarray, x: int, y: int, width: int, height: int, full_width: int, full_height: int
           ) -> np.ndarray:
    """``matrix`` (a ``full_width`` x ``full_height`` frame's projection)
    for the ``width`` x ``height`` pixels at ``x``, ``y`` (from the bottom
    left) alone: the region's raster is the frame's, pixel centre for pixel
    centre (Render Region: only its pixels are drawn)."""
    if (x, y, width, height) == (0, 0, full_width, full_height):
        return np.asarray(matrix, float)
    crop = np.eye(4)
    crop[0, 0], crop[0, 3] = full_width / width, (full_width - 2.0 * x - width) / width
    crop[1, 1], crop[1, 3] = full_height / height, (full_height - 2.0 * y - height) / height
    return crop @ np.asarray(matrix, float)


def sample_offsets(count: int) -> np.ndarray:
    """``count`` sub-pixel offsets (count, 2) from the pixel centre, in
    (-0.5, 0.5): the centre itself for one sample (GL's aliased image, the
    oracle's rays), else a Hammersley set, one sample in each of ``count``
    columns of the pixel and (for a power of two) each of ``count`` rows,
    averaged with equal weights like Cycles' box filter of width 1."""
    if count < 1:
        raise ValueError(f"samples must be at least 1, got {count}")
    if count == 1:
        return np.zeros((1, 2))
    index = np.arange(count)
    x = (index + 0.5) / count
    y = np.zeros(count)
    bit, rest = 0.5, index.copy()
    while rest.any():  # the radical inverse in base 2 (van der Corput)
        y += bit * (rest & 1)
        rest >>= 1
        bit /= 2.0
    return np.stack([x, y + 0.5 / count], axis=1) - 0.5


def _radical_inverse(index: np.ndarray, base: int) -> np.ndarray:
    value, scale, rest = np.zeros(len(index)), 1.0 / base, index.copy()
    while rest.any():
        value += scale * (rest % base)
        rest //= base
        scale /= base
    return value


def lens_points(count: int, blades: int = 0, rotation: float = 0.0, ratio: float = 1.0) -> np.ndarray:
    """``count`` points (count, 2) on an aperture of radius 1, camera x and
    y, spread as the accumulation buffer spreads them (the Red Book's depth
    of field): the centre for one sample, else a Halton set in bases 3 and
    5 (apart from the pixel offsets' bases) mapped as Cycles maps its lens
    samples (``kernel/camera/camera.h``): a disk (``sample_uniform_disk``,
    concentric), or with 3 blades or more a regular polygon rotated by
    ``rotation`` (``regular_polygon_sample``); x divided by ``ratio``."""
    if count < 1:
        raise ValueError(f"samples must be at least 1, got {count}")
    if count == 1:
        return np.zeros((1, 2))
    index = np.arange(count)
    u, v = _radical_inverse(index + 1, 3), _radical_inverse(index + 1, 5)
    if blades >= 3:
        corner = np.floor(u * blades)
        u = np.sqrt(u * blades - corner)
        v, u = v * u, 1.0 - u
        angle = math.pi / blades
        px, py = (u + v) * math.cos(angle), (u - v) * math.sin(angle)
        turn = rotation + corner * 2.0 * math.pi / blades
        points = np.stack([np.cos(turn) * px - np.sin(turn) * py, np.sin(turn) * px + np.cos(turn) * py], axis=1)
    else:
        a, b = 2.0 * u - 1.0, 2.0 * v - 1.0  # Shirley's concentric map
        wide = np.abs(a) > np.abs(b)
        radius = np.where(wide, a, b)
        safe = np.where(radius == 0.0, 1.0, radius)
        phi = np.where(wide, (math.pi / 4.0) * b / safe, math.pi / 2.0 - (math.pi / 4.0) * a / safe)
        points = np.stack([radius * np.cos(phi), radius * np.sin(phi)], axis=1)
    points[:, 0] /= ratio if ratio > 0.0 and math.isfinite(ratio) else 1.0
    return points


def shutter_times(count: int, shutter: float, position: str = "CENTER") -> np.ndarray:
    """When each of ``count`` samples is drawn, in frames from the frame
    (count,): stratified over the shutter (``shutter`` frames long, open
    around the frame for CENTER, from it for START, up to it for END, as
    Cycles places it), in an order apart from the pixel offsets' (the
    radical inverse in base 7 ranks them).  One sample: the frame itself."""
    if count < 1:
        raise ValueError(f"samples must be at least 1, got {count}")
    if count == 1:
        return np.zeros(1)
    order = np.argsort(_radical_inverse(np.arange(count) + 1, 7), kind="stable")
    fraction = (np.argsort(order, kind="stable") + 0.5) / count
    start = {"START": 0.0, "END": -1.0}.get(position, -0.5)
    return (start + fraction) * max(float(shutter), 0.0)


def through_lens(matrix: np.ndarray, lens: Sequence[float], focus: float) -> np.ndarray:
    """The projection ``matrix`` (of camera space) seen from the point
    ``lens`` (camera x, y) of the aperture: the eye moved there and the
    frustum sheared so that the plane ``focus`` in front of the camera
    stays where it was (the Red Book's ``accPerspective``), which is the
    thin lens's ray through that point to the focal plane.  The depth along
    the view axis is unchanged."""
    lx, ly = float(lens[0]), float(lens[1])
    shear = np.eye(4)
    shear[0, 2], shear[0, 3] = -lx / focus, -lx
    shear[1, 2], shear[1, 3] = -ly / focus, -ly
    return np.asarray(matrix, float) @ shear


def view_axis(camera_matrix: np.ndarray) -> np.ndarray:
    """The camera's backward axis (its +Z), unit: the view vector of an
    infinite viewer."""
    axis = np.asarray(camera_matrix, float)[:3, 2]
    length = float(np.linalg.norm(axis))
    return axis / length if length > 0.0 and math.isfinite(length) else np.array([0.0, 0.0, 1.0])


def _cofactors(linear: np.ndarray) -> tuple[np.ndarray, float]:
    """The cofactor matrix of a 3x3 and its determinant, in closed form:
    ``np.linalg`` goes through LAPACK, whose threads make a 3x3 inverse
    take milliseconds on a loaded machine (a frame pays it per object)."""
    (a, b, c), (d, e, f), (g, h, i) = linear.tolist()
    cofactors = np.array(((e * i - f * h, f * g - d * i, d * h - e * g),
                          (c * h - b * i, a * i - c * g, b * g - a * h),
                          (b * f - c * e, c * d - a * f, a * e - b * d)))
    return cofactors, a * cofactors[0, 0] + b * cofactors[0, 1] + c * cofactors[0, 2]


def normal_matrix(model: np.ndarray) -> np.ndarray | None:
    """The inverse transpose of ``model``'s 3x3 (normals to world space),
    or None for a singular transform (it draws nothing, as in Cycles)."""
    linear = np.asarray(model, float)[:3, :3]
    if not np.isfinite(linear).all():
        return None
    cofactors, determinant = _cofactors(linear)
    if abs(determinant) < 1e-300 or not math.isfinite(determinant):
        return None
    return cofactors / determinant


def determinant(model: np.ndarray) -> float:
    """The determinant of ``model``'s 3x3 (negative: a mirroring transform)."""
    return _cofactors(np.asarray(model, float)[:3, :3])[1]


def affine_inverse(matrix: np.ndarray) -> np.ndarray:
    """The inverse of an affine 4x4 (a world matrix: last row 0, 0, 0, 1),
    in closed form (see ``_cofactors``); NaN where it has none."""
    matrix = np.asarray(matrix, float)
    inverse = np.eye(4)
    cofactors, det = _cofactors(matrix[:3, :3])
    linear = cofactors.T / det if det != 0.0 else np.full((3, 3), np.nan)
    inverse[:3, :3] = linear
    inverse[:3, 3] = -linear @ matrix[:3, 3]
    return inverse

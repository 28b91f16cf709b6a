"""4x4 camera-to-world matrices in float64 (columns: right, up, backward,
position; Blender's camera looks down its local -Z with +Y up)."""

from __future__ import annotations

import math
from typing import Sequence, Union

import numpy as np

#: A 3-vector as the callers hold one: a tuple, a list or an array.
Vector = Union[Sequence[float], np.ndarray]

WORLD_UP = np.array([0.0, 0.0, 1.0])
FLOAT32_MAX = float(np.finfo(np.float32).max)


def representable(values) -> bool:
    """Finite and inside float32, which is how Blender stores poses and
    operator inputs: there an Inf arrives as +-FLOAT32_MAX, and a NaN in a
    camera matrix turns its location to NaN and its scale to zero."""
    return bool(np.all(np.abs(np.asarray(values, float)) < FLOAT32_MAX))


def rotation(axis: Vector, angle: float) -> np.ndarray:
    """3x3 right-handed rotation by ``angle`` about ``axis`` (Rodrigues)."""
    a = np.asarray(axis, float)
    n = np.linalg.norm(a)
    if n == 0.0 or angle == 0.0:
        return np.eye(3)
    x, y, z = a / n
    c, s = math.cos(angle), math.sin(angle)
    k = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + s * k + (1.0 - c) * (k @ k)


def euler_xyz(angles: Vector) -> np.ndarray:
    """X, then Y, then Z (Blender's XYZ Euler): Rz @ Ry @ Rx."""
    ax, ay, az = angles
    return rotation((0, 0, 1), az) @ rotation((0, 1, 0), ay) @ rotation((1, 0, 0), ax)


def euler_from(rot: np.ndarray) -> np.ndarray:
    """Inverse of :func:`euler_xyz` (pitch in [-pi/2, pi/2])."""
    sy = -rot[2, 0]
    ay = math.asin(max(-1.0, min(1.0, sy)))
    if abs(sy) < 1.0 - 1e-12:
        ax = math.atan2(rot[2, 1], rot[2, 2])
        az = math.atan2(rot[1, 0], rot[0, 0])
    else:  # gimbal lock: fold the X angle into Z
        ax = 0.0
        az = math.atan2(-rot[0, 1], rot[1, 1])
    return np.array([ax, ay, az])


def compose(rot: np.ndarray, position: Vector) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = rot
    m[:3, 3] = position
    return m


def translation(offset: Vector) -> np.ndarray:
    return compose(np.eye(3), offset)


def orthonormalize(matrix: np.ndarray) -> np.ndarray:
    """The nearest rigid pose: Gram-Schmidt on the backward then up axes,
    so repeated increments never drift into shear or scale."""
    m = np.array(matrix, float)
    z = m[:3, 2] / np.linalg.norm(m[:3, 2])
    y = m[:3, 1] - z * (z @ m[:3, 1])
    y /= np.linalg.norm(y)
    m[:3, 0], m[:3, 1], m[:3, 2] = np.cross(y, z), y, z
    m[3] = (0.0, 0.0, 0.0, 1.0)
    return m


def look_at(eye: Vector, target: Vector, up: Vector = WORLD_UP,
            fallback_up: Vector = (0.0, 1.0, 0.0)) -> np.ndarray:
    """Camera-to-world matrix of gluLookAt(eye, target, up).  An up parallel
    to the view (or eye == target) falls back to ``fallback_up`` so the
    result is never singular."""
    eye = np.asarray(eye, float)
    f = np.asarray(target, float) - eye
    if np.linalg.norm(f) < 1e-12:
        f = np.array([0.0, 0.0, -1.0])
    f /= np.linalg.norm(f)
    for candidate in (up, fallback_up, (1.0, 0.0, 0.0)):
        s = np.cross(f, np.asarray(candidate, float))
        if np.linalg.norm(s) > 1e-9:
            break
    s /= np.linalg.norm(s)
    u = np.cross(s, f)
    return compose(np.column_stack([s, u, -f]), eye)

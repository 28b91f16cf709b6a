"""The five navigation modes of the course, one small controller each.

A controller takes the camera-to-world matrix, one increment of abstract
input (:class:`Motion`) and the camera's persistent :class:`NavState`, and
returns the new matrix.  Absolute modes keep their state in world terms;
relative modes compose the increment in the camera's frame of the previous
frame (the seed's "incremental relative motion": V' = I V, so
matrix_world' = matrix_world @ I^-1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import math3d

Vec3 = tuple[float, float, float]


@dataclass
class Motion:
    """One increment.  ``rotate``: radians (world axes for ROTATE_TRANSLATE,
    camera axes for FLY), X then Y then Z; ``translate``: world axes
    (ROTATE_TRANSLATE, the eye in LOOKAT) or camera axes (FLY, MOUSELOOK);
    ``mouse``: pixels, y up; ``target``: moves the look-at point."""

    rotate: Vec3 = (0.0, 0.0, 0.0)
    translate: Vec3 = (0.0, 0.0, 0.0)
    mouse: tuple[float, float] = (0.0, 0.0)
    target: Vec3 = (0.0, 0.0, 0.0)


@dataclass
class NavState:
    """What a camera remembers between steps: the look-at point, the
    absolute angles and position of ROTATE_TRANSLATE, and the pose last
    written (to notice when something else moved the camera)."""

    target: np.ndarray | None = None
    angles: np.ndarray | None = None
    position: np.ndarray | None = None
    last_matrix: np.ndarray | None = None

    def moved_elsewhere(self, matrix: np.ndarray, tolerance: float = 1e-5) -> bool:
        return self.last_matrix is None or not np.allclose(self.last_matrix, matrix, atol=tolerance)


DEFAULT_TARGET_DISTANCE = 10.0


def _target(matrix: np.ndarray, state: NavState) -> np.ndarray:
    """The stored look-at point, or one straight ahead on first use."""
    if state.target is None:
        state.target = matrix[:3, 3] - matrix[:3, 2] * DEFAULT_TARGET_DISTANCE
    return state.target


@dataclass
class RotateTranslate:
    """Absolute: roll/pitch/yaw about the world axes and a world position,
    summed (so key order does not matter), the camera rebuilt from them."""

    def step(self, matrix: np.ndarray, motion: Motion, state: NavState) -> np.ndarray:
        if state.angles is None or state.moved_elsewhere(matrix):
            state.angles = math3d.euler_from(math3d.orthonormalize(matrix)[:3, :3])
            state.position = matrix[:3, 3].copy()
        state.angles = state.angles + np.asarray(motion.rotate, float)
        state.position = state.position + np.asarray(motion.translate, float)
        return math3d.compose(math3d.euler_xyz(state.angles), state.position)


@dataclass
class LookAt:
    """Absolute: gluLookAt(eye, target, up) in world coordinates; keys move
    the eye (``translate``) and the target (``target``)."""

    up: Vec3 = (0.0, 0.0, 1.0)

    def step(self, matrix: np.ndarray, motion: Motion, state: NavState) -> np.ndarray:
        target = _target(matrix, state) + np.asarray(motion.target, float)
        state.target = target
        eye = matrix[:3, 3] + np.asarray(motion.translate, float)
        return math3d.look_at(eye, target, self.up, fallback_up=matrix[:3, 1])


@dataclass
class RollingBall:
    """Relative (Hanson's rolling ball): a drag (dx, dy) turns the scene by
    atan(|d| / R) about (-dy, dx, 0) in camera coordinates, i.e. the camera
    orbits the target the opposite way; the distance is kept."""

    radius: float = 300.0

    def step(self, matrix: np.ndarray, motion: Motion, state: NavState) -> np.ndarray:
        target = _target(matrix, state) + np.asarray(motion.target, float)
        state.target = target
        dx, dy = motion.mouse
        length = math.hypot(dx, dy)
        if length == 0.0:
            return matrix.copy()
        angle = math.atan(length / max(self.radius, 1e-9))
        axis_world = matrix[:3, :3] @ np.array([-dy, dx, 0.0])
        turn = math3d.rotation(axis_world, -angle)
        out = np.eye(4)
        out[:3, :3] = turn @ matrix[:3, :3]
        out[:3, 3] = target + turn @ (matrix[:3, 3] - target)
        return math3d.orthonormalize(out)


@dataclass
class Fly:
    """Relative: move along the camera's axes, then turn about them (X, Y,
    Z), composed on the camera's own frame: matrix' = matrix @ I^-1."""

    def step(self, matrix: np.ndarray, motion: Motion, state: NavState) -> np.ndarray:
        increment_inverse = math3d.translation(motion.translate) @ math3d.compose(
            math3d.euler_xyz(motion.rotate), (0.0, 0.0, 0.0))
        return math3d.orthonormalize(matrix @ increment_inverse)


@dataclass
class Mouselook:
    """Relative, first-person: mouse x yaws about world up, mouse y pitches
    about the camera's right axis (clamped short of +-90 degrees), never any
    roll; ``translate`` moves in the camera frame."""

    sensitivity: float = 0.004  # radians per pixel
    pitch_limit: float = math.radians(89.0)

    def step(self, matrix: np.ndarray, motion: Motion, state: NavState) -> np.ndarray:
        forward = -matrix[:3, 2] / np.linalg.norm(matrix[:3, 2])
        yaw = math.atan2(forward[1], forward[0])
        pitch = math.asin(max(-1.0, min(1.0, forward[2])))
        if abs(forward[2]) > 1.0 - 1e-12:  # looking straight up or down: keep heading from 'up'
            up = matrix[:3, 1]
            yaw = math.atan2(-up[1] * np.sign(forward[2]), -up[0] * np.sign(forward[2]))
        dx, dy = motion.mouse
        yaw -= dx * self.sensitivity
        pitch = max(-self.pitch_limit, min(self.pitch_limit, pitch + dy * self.sensitivity))
        f = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
        right = np.array([math.sin(yaw), -math.cos(yaw), 0.0])
        up = np.cross(right, f)
        rot = np.column_stack([right, up, -f])
        return math3d.compose(rot, matrix[:3, 3] + rot @ np.asarray(motion.translate, float))


CONTROLLERS = {
    "ROTATE_TRANSLATE": RotateTranslate,
    "LOOKAT": LookAt,
    "ROLLING_BALL": RollingBall,
    "FLY": Fly,
    "MOUSELOOK": Mouselook,
}


def controller_for(mode: str, **options):
    try:
        cls = CONTROLLERS[mode]
    except KeyError:
        raise ValueError(f"unknown navigation mode {mode!r}; expected one of {sorted(CONTROLLERS)}") from None
    return cls(**options)

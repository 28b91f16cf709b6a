"""Keep a camera's :class:`NavState` in its custom properties, so the
look-at target and absolute angles survive between steps and in the file."""

from __future__ import annotations

import bpy
import numpy as np

from ...core.navigation import NavState

PROPS = {"target": "ff_nav_target", "angles": "ff_nav_angles", "position": "ff_nav_position",
         "last_matrix": "ff_nav_last"}


def load(obj: bpy.types.Object) -> NavState:
    state = NavState()
    for attr, prop in PROPS.items():
        if prop in obj:
            value = np.array(obj[prop], float)
            setattr(state, attr, value.reshape(4, 4) if attr == "last_matrix" else value)
    return state


def save(obj: bpy.types.Object, state: NavState) -> None:
    for attr, prop in PROPS.items():
        value = getattr(state, attr)
        if value is not None:
            obj[prop] = [float(x) for x in np.asarray(value).reshape(-1)]


def matrix_of(obj: bpy.types.Object) -> np.ndarray:
    return np.array(obj.matrix_world, float)


def write(obj: bpy.types.Object, matrix: np.ndarray, state: NavState) -> None:
    """Set the pose (float32 in Blender) and remember it as written."""
    from mathutils import Matrix
    obj.matrix_world = Matrix(matrix.tolist())
    state.last_matrix = np.array(obj.matrix_world, float)
    save(obj, state)

"""Keep a camera's :class:`NavState` in its custom properties, so the
look-at target and absolute angles survive between steps and in the file."""

from __future__ import annotations

import bpy
import numpy as np

from ...core.navigation import NavState

PROPS = {"target": "ff_nav_target", "angles": "ff_nav_angles", "position": "ff_nav_position",
         "last_matrix": "ff_nav_last"}
SIZES = {"target": 3, "angles": 3, "position": 3, "last_matrix": 16}


def _stored(obj: bpy.types.Object, prop: str, size: int) -> np.ndarray | None:
    """The property as ``size`` finite floats, else None: custom properties
    are editable by hand, and a wrong one must read as absent, not raise."""
    value = obj.get(prop)
    if value is None or isinstance(value, str):
        return None
    try:
        array = np.array(value, float)
    except (TypeError, ValueError):
        return None
    return array if array.shape == (size,) and np.isfinite(array).all() else None


def load(obj: bpy.types.Object) -> NavState:
    """The stored state; missing or unreadable values start fresh."""
    values = {attr: _stored(obj, prop, SIZES[attr]) for attr, prop in PROPS.items()}
    if values["angles"] is None or values["position"] is None:  # Rotate/Translate keeps them as a pair
        values["angles"] = values["position"] = None
    if values["last_matrix"] is not None:
        values["last_matrix"] = values["last_matrix"].reshape(4, 4)
    return NavState(**values)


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

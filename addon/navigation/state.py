"""Keep a camera's :class:`NavState` in its custom properties, so the
look-at target and absolute angles survive between steps and in the file,
and tell which of its constraints take its pose away from navigation."""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from ...core.navigation import NavState

PROPS = {"target": "ff_nav_target", "angles": "ff_nav_angles", "position": "ff_nav_position",
         "last_matrix": "ff_nav_last"}
SIZES = {"target": 3, "angles": 3, "position": 3, "last_matrix": 16}

# What a location-only write leaves as it was.
ROTATION_AND_SCALE = ("rotation_euler", "rotation_quaternion", "rotation_axis_angle", "scale")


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


def write(obj: bpy.types.Object, matrix: np.ndarray, state: NavState, location_only: bool = False) -> None:
    """Set the pose (float32 in Blender) and remember it as written.  With
    ``location_only`` the rotation and scale channels are kept, for a camera
    whose rotation a constraint sets: only its position is its own."""
    from mathutils import Matrix
    kept = {name: tuple(getattr(obj, name)) for name in ROTATION_AND_SCALE} if location_only else {}
    obj.matrix_world = Matrix(matrix.tolist())
    for name, value in kept.items():
        setattr(obj, name, value)
    state.last_matrix = np.array(obj.matrix_world, float)
    save(obj, state)


# Constraint types that set or limit an object's rotation but keep its location.
KEEPS_LOCATION = {"TRACK_TO", "DAMPED_TRACK", "LOCKED_TRACK", "COPY_ROTATION", "LIMIT_ROTATION", "STRETCH_TO"}
# Constraint types that never touch the rotation.
LEAVES_ROTATION = {"COPY_LOCATION", "COPY_SCALE", "LIMIT_LOCATION", "LIMIT_SCALE", "LIMIT_DISTANCE",
                   "MAINTAIN_VOLUME", "CLAMP_TO", "FLOOR"}


def _takes_over(con: bpy.types.Constraint) -> str | None:
    """Return "rotation" for a constraint that sets the rotation and keeps the
    location, "transform" for one that sets both (or one not known to keep
    the location), None for one that leaves the rotation alone."""
    if (con.type in LEAVES_ROTATION or (con.type == "FOLLOW_PATH" and not con.use_curve_follow)
            or (con.type == "SHRINKWRAP" and not con.use_track_normal)
            or (con.type == "TRANSFORM" and con.map_to != "ROTATION")
            or (con.type == "LIMIT_ROTATION" and not (con.use_limit_x or con.use_limit_y or con.use_limit_z))):
        return None
    return "rotation" if con.type in KEEPS_LOCATION or con.type == "TRANSFORM" else "transform"


@dataclass(frozen=True)
class RotationOverride:
    """An active constraint that sets a camera's rotation, so navigation
    cannot turn it; with ``keeps_location`` it can still move it."""

    camera: str
    constraint: str
    label: str
    keeps_location: bool

    def message(self) -> str:
        article = "an" if self.label[0] in "AEIOU" else "a"
        named = "" if self.constraint == self.label else f" '{self.constraint}'"
        which = f"Camera '{self.camera}' has {article} {self.label} constraint{named}"
        if self.keeps_location:
            return f"{which} that overrides its rotation: navigation moves its location only"
        return (f"{which} that overrides its whole transform: navigation leaves it unchanged "
                "(disable the constraint to navigate)")


def rotation_override(obj: bpy.types.Object) -> RotationOverride | None:
    """The enabled constraint (influence > 0, valid target) that takes over
    the rotation; one that takes the whole transform wins over one that
    keeps the location, since then nothing navigation writes would show."""
    found = None
    for con in obj.constraints:
        effect = _takes_over(con) if con.enabled and con.influence > 0.0 and con.is_valid else None
        if effect is None:
            continue
        label = con.bl_rna.properties["type"].enum_items[con.type].name
        override = RotationOverride(obj.name, con.name, label, keeps_location=effect == "rotation")
        if not override.keeps_location:
            return override
        found = found or override
    return found

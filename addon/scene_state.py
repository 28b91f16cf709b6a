"""Read a Blender scene into the plain parameters of ``core.lighting``.

This is the one place that knows how Blender's data maps to GL state; the
node generator and the oracle adapter both start from what it returns.
Non-finite numbers (NaN, Inf set through the Python API) are replaced here
by the property's default, so they never reach a node tree.
"""

from __future__ import annotations

import math
from typing import Sequence

import bpy
from mathutils import Vector

from ..core.lighting import LightParams, MaterialParams, SceneParams

KINDS = {"SUN": "DIRECTIONAL", "POINT": "POINT", "AREA": "POINT", "SPOT": "SPOT"}


def _finite(value: float, default: float) -> float:
    value = float(value)
    return value if math.isfinite(value) else default


def _colour(value: Sequence[float], default: float) -> tuple[float, float, float]:
    r, g, b = (max(0.0, _finite(c, default)) for c in value[:3])
    return (r, g, b)


def scene_params(scene: bpy.types.Scene) -> SceneParams:
    ff = scene.fixed_function
    return SceneParams(global_ambient=_colour(ff.global_ambient, 0.2), local_viewer=ff.local_viewer,
                       two_sided=ff.two_sided, clamp=ff.clamp)


def material_params(material: bpy.types.Material) -> MaterialParams:
    ff = material.fixed_function
    return MaterialParams(name=material.name, model=ff.model, ambient=_colour(ff.ambient, 0.2),
                          diffuse=_colour(ff.diffuse, 0.8), specular=_colour(ff.specular, 0.0),
                          emission=_colour(ff.emission, 0.0), shininess=max(0.0, _finite(ff.shininess, 0.0)))


def renders(obj: bpy.types.Object) -> bool:
    """Whether the object appears in renders (its own and its collections' flags)."""
    if obj.hide_render:
        return False
    return not obj.users_collection or any(not c.hide_render for c in obj.users_collection)


def light_objects(scene: bpy.types.Scene) -> list[bpy.types.Object]:
    """The scene's rendered lights, sorted by name so slots are stable."""
    return sorted((o for o in scene.objects if o.type == "LIGHT" and renders(o)), key=lambda o: o.name)


def light_params(obj: bpy.types.Object) -> LightParams:
    light = obj.data
    ff = light.fixed_function
    colour = tuple(light.color)
    kind = KINDS.get(light.type, "POINT")
    return LightParams(
        name=obj.name, kind=kind, space=ff.space,
        ambient=_scaled(colour, ff.ambient, 0.0), diffuse=_scaled(colour, ff.diffuse, 1.0),
        specular=_scaled(colour, ff.specular, 1.0),
        constant_attenuation=max(0.0, _finite(ff.constant_attenuation, 1.0)),
        linear_attenuation=max(0.0, _finite(ff.linear_attenuation, 0.0)),
        quadratic_attenuation=max(0.0, _finite(ff.quadratic_attenuation, 0.0)),
        spot_cutoff=light.spot_size / 2.0 if kind == "SPOT" else math.pi,
        spot_exponent=max(0.0, _finite(ff.spot_exponent, 0.0)) if kind == "SPOT" else 0.0,
        matrix=tuple(tuple(row) for row in obj.matrix_world),
    )


def _scaled(colour: Sequence[float], term: Sequence[float], default: float) -> tuple[float, float, float]:
    base = _colour(colour, 1.0)
    t = _colour(term, default)
    return (base[0] * t[0], base[1] * t[1], base[2] * t[2])


def bounding_sphere(obj: bpy.types.Object) -> tuple[tuple[float, float, float], float]:
    """World-space centre and radius enclosing the object's bounding box."""
    m = obj.matrix_world
    corners = [m @ Vector(c) for c in obj.bound_box]
    centre = sum(corners, Vector()) / len(corners)
    return tuple(centre), max((c - centre).length for c in corners)


def scene_materials(scene: bpy.types.Scene) -> dict[bpy.types.Material, list[bpy.types.Object]]:
    """Materials used by the scene's objects, with the objects using each."""
    users: dict[bpy.types.Material, list[bpy.types.Object]] = {}
    for obj in scene.objects:
        for slot in getattr(obj, "material_slots", ()):
            if slot.material is not None:
                users.setdefault(slot.material, []).append(obj)
    return users

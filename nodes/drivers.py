"""Numbers that follow their animated sources with no sync: drivers.

A number of the plan (``core.plan.numbers``) that reads an animated
property (a keyframed colour, attenuation, spot size...) is not written
but *driven*: a driver with a simple expression (no Python, so it runs
with auto-run off), written from the number's expression as the plan
states it (``core.plan.number_expressions``, ``core.expression``), reads
the material's, the light's and the scene's properties each frame, with
the value at sync as the fallback where a path cannot be read (the add-on
disabled).  :func:`material_numbers` gives a tree's numbers with those
drivers in place; :func:`write` puts numbers and drivers into sockets,
changing only what differs.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence, cast

import bpy

from ..core import expression
from ..core.identity import LightRef
from ..core.lighting import LightParams, MaterialKey, MaterialParams, SceneParams
from ..core.plan import number_expressions, numbers
from ..core.plan import Number as PlanNumber
from .graph import holds, set_vector


@dataclass(frozen=True)
class Variable:
    """One driver variable: a property of an ID, or of the rendering scene
    (``id`` None: a Context Property)."""

    name: str
    id: bpy.types.ID | None
    path: str
    fallback: float

    def spec(self) -> tuple:
        """What the driver reads (the fallback, a value at sync, is not
        compared: it would change on every frame of an animation)."""
        return (self.name, self.id.name_full if self.id is not None else "", type(self.id).__name__, self.path)


@dataclass(frozen=True)
class Driven:
    """A number computed each frame from its sources; ``value`` is what it
    is at sync (the socket's own value, under the driver)."""

    expression: str
    variables: tuple[Variable, ...]
    value: float

    def spec(self) -> tuple:
        return (self.expression, tuple(v.spec() for v in self.variables))


Number = float | Driven
Values = dict[tuple[str, "str | int"], "Number | tuple[Number, ...]"]


def spec(value) -> object:
    """A number as plain values: a driven one by what it reads."""
    if isinstance(value, Driven):
        return value.spec()
    if isinstance(value, tuple):
        return tuple(spec(v) for v in value)
    return value


def digest(values: Values) -> str:
    return repr(sorted((k, spec(v)) for k, v in values.items()))


def animated_paths(owner: bpy.types.ID | None) -> set[str]:
    """Data paths that an action (active or in the NLA) or a driver of
    ``owner`` writes."""
    paths: set[str] = set()
    data = getattr(owner, "animation_data", None)
    if data is None:
        return paths
    actions = [data.action] + [strip.action for track in data.nla_tracks for strip in track.strips]
    for action in actions:
        if action is None:
            continue
        for layer in action.layers:
            for strip in layer.strips:
                for bag in strip.channelbags:
                    paths.update(fc.data_path for fc in bag.fcurves)
    paths.update(fc.data_path for fc in data.drivers)
    return paths


def material_numbers(key: MaterialKey, material: MaterialParams, lights: Sequence[LightParams],
                     scene: SceneParams, blender_material: bpy.types.Material, sources: dict) -> Values:
    """The plan's numbers for ``key`` (``core.plan.numbers``), each one that
    reads an animated property a :class:`Driven` written from the number's
    own expression (``core.plan.number_expressions``): a property of the
    material, of a light (``sources``: ``core.identity.LightSource``
    by name) or of its object, keyframed or driven; of the scene, keyframed
    or differing between the scenes sharing the material
    (``SceneParams.varying``)."""
    values: Values = dict(numbers(key, material, lights, scene))
    read_from = [blender_material] + [o for lk in key.lights for o in (sources[lk.name].obj.data, sources[lk.name].obj)]
    paths: dict[int, set[str]] = {o.as_pointer(): animated_paths(o) for o in read_from}  # by ID: wrappers come and go
    if not scene.varying and not any(paths.values()):
        return values  # nothing read is animated: every number a constant
    varying = {p for name in scene.varying for p in expression.props(expression.FIELDS["scene"][name])}
    scene_values = {prop: getattr(scene, name) for name, prop in expression.FIELDS["scene"].items()}

    def owner(prop: expression.Prop, light: LightRef) -> bpy.types.ID | None:
        if prop.owner == "scene":
            return None
        if prop.owner == "material":
            return blender_material
        return sources[light].obj.data if prop.owner == "light" else sources[light].obj

    def animated(prop: expression.Prop, light: LightRef) -> bool:
        if prop.owner == "scene":
            return prop in varying
        data = owner(prop, light)
        return data is not None and prop.path in paths[data.as_pointer()]

    for where, number, reads in _expressions(key, material.model == "LAMBERT"):
        if not any(animated(prop, number.light) for prop in reads):
            continue
        owners = {prop: owner(prop, number.light) for prop in reads}
        current = {prop: expression.read_prop(prop, scene_values[prop] if owners[prop] is None else
                                              _resolve(owners[prop], prop)) for prop in reads}
        values[where] = _driven(number.expr, reads, owners, current, cast(expression.Value, values[where]))
    return values


@lru_cache(maxsize=1024)
def _expressions(key: MaterialKey, lambert: bool) -> tuple[tuple[tuple, PlanNumber, tuple[expression.Prop, ...]], ...]:
    """The key's numbers, each with the properties it reads."""
    return tuple((where, number, tuple(expression.props(number.expr)))
                 for where, number in number_expressions(key, lambert).items())


@lru_cache(maxsize=None)
def _expanded(expr: expression.Expr) -> expression.Expr:
    return expression.expand(expr)


def _resolve(owner: bpy.types.ID, prop: expression.Prop):
    value = owner.path_resolve(prop.path)
    return tuple(value) if prop.size > 1 else float(value)


def _driven(expr: expression.Expr, reads: tuple[expression.Prop, ...], owners: dict, current: dict,
            value: expression.Value) -> "Driven | tuple[Driven, ...]":
    """``expr`` as a driver per channel, its variables named a, b, c... in
    the order it reads them, each falling back to its value at sync."""
    names = {prop: "abcdefghijklmnopqrstuvwxyz"[i] for i, prop in enumerate(reads)}
    text = _expanded(expr)

    def one(channel: int, at_sync: float) -> Driven:
        variables = tuple(Variable(names[prop], owners[prop], prop.path + (f"[{channel}]" if prop.size > 1 else ""),
                                   current[prop][channel] if prop.size > 1 else current[prop])
                          for prop in reads)
        return Driven(expression.driver_text(text, names, channel), variables, at_sync)
    if isinstance(value, tuple):
        return tuple(one(c, v) for c, v in enumerate(value))
    return one(-1, value)


# --------------------------------------------------------------------------
# Writing


def is_driven(value) -> bool:
    """Whether a number (or any channel of a tuple of them) is driven."""
    return any(isinstance(v, Driven) for v in (value if isinstance(value, tuple) else (value,)))


def write(tree: bpy.types.ID, socket: bpy.types.NodeSocket, value, with_drivers: bool = True) -> int:
    """Write one number (a float, a Driven, or a tuple of them) into
    ``socket`` of ``tree``'s node: the constant where it differs (a vector
    or colour in place: ``graph.set_vector``, the caller tags the tree for
    update), a driver where it is driven, none where it is not
    (``with_drivers``); how many changed.  An RGB fills a colour socket's
    alpha with 1, a colour goes into a vector socket as its RGB."""
    channels = value if isinstance(value, tuple) else (value,)
    current = socket.default_value
    if isinstance(value, tuple):
        size = len(current)
        channels = channels[:size] + (1.0,) * (size - len(channels))
    constant = tuple(v.value if isinstance(v, Driven) else v for v in channels)
    written = 0
    if isinstance(value, tuple):
        if not holds(current, constant):
            set_vector(socket, constant)
            written += not is_driven(value)  # under a driver: what it shows, not a change
    elif not holds(current, constant[0]):
        socket.default_value = constant[0]
        written += not is_driven(value)
    if with_drivers:
        for channel, number in enumerate(channels):
            written += set_driver(tree, socket, channel if isinstance(value, tuple) else -1, number)
    return written


def set_driver(tree: bpy.types.ID, socket: bpy.types.NodeSocket, index: int, number: Number) -> int:
    """Make the socket channel driven by ``number`` (a :class:`Driven`) or
    not driven (a constant); 1 if anything changed."""
    if tree.animation_data is None and not isinstance(number, Driven):
        return 0  # no driver in the tree, none wanted
    path = socket.path_from_id("default_value")
    drivers = tree.animation_data.drivers if tree.animation_data is not None else None
    existing = drivers.find(path, index=max(index, 0)) if drivers is not None else None
    if not isinstance(number, Driven):
        if existing is None:
            return 0
        socket.driver_remove("default_value", index)
        return 1
    if existing is not None and _driver_spec(existing.driver) == number.spec():
        return 0
    if existing is not None:
        socket.driver_remove("default_value", index)
    driver = keyless_driver(socket, index).driver
    driver.type = "SCRIPTED"
    for variable in number.variables:
        var = driver.variables.new()
        var.name = variable.name
        target = var.targets[0]
        if variable.id is None:
            var.type = "CONTEXT_PROP"
            target.context_property = "ACTIVE_SCENE"
        else:
            var.type = "SINGLE_PROP"
            target.id_type = _ID_TYPES[type(variable.id).__name__]
            target.id = variable.id
        target.data_path = variable.path
        target.use_fallback_value = True
        target.fallback_value = variable.fallback
    driver.expression = number.expression
    return 1


def keyless_driver(socket: bpy.types.NodeSocket, index: int = -1) -> bpy.types.FCurve:
    """An AVERAGE driver whose curve has no keys.  A new driver curve maps
    its value through two Bezier keys, (0, 0) and (1, 1): that costs an ulp
    and zeroes values near +1e-5.  With no keys the value passes exactly."""
    curve = socket.driver_add("default_value", index)
    while curve.keyframe_points:
        curve.keyframe_points.remove(curve.keyframe_points[0], fast=True)
    curve.driver.type = "AVERAGE"
    return curve


_ID_TYPES = {"Material": "MATERIAL", "Scene": "SCENE", "Object": "OBJECT"}
_ID_TYPES.update({name: "LIGHT" for name in ("PointLight", "SpotLight", "SunLight", "AreaLight", "Light")})


def _driver_spec(driver: bpy.types.Driver) -> tuple:
    return (driver.expression, tuple(
        (v.name, v.targets[0].id.name_full if v.type == "SINGLE_PROP" and v.targets[0].id is not None else "",
         type(v.targets[0].id).__name__ if v.type == "SINGLE_PROP" else "NoneType", v.targets[0].data_path)
        for v in driver.variables))

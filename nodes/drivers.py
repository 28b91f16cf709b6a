"""Numbers that follow their animated sources with no sync: drivers.

A number of the plan (``core.plan.numbers``) whose source is animated (a
keyframed colour, attenuation, spot size...) is not written but *driven*:
a driver with a simple expression (no Python, so it runs with auto-run
off) reads the material's and the light's properties each frame, with the
value at sync as the fallback where a path cannot be read (the add-on
disabled).  :func:`material_numbers` gives a tree's numbers with those
drivers in place; :func:`write` puts numbers and drivers into sockets,
changing only what differs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence, cast

import bpy

from ..core.lighting import (COLOR_MATERIAL, FOG_STEP_SCALE, LightParams, MaterialKey, MaterialParams, SceneParams,
                             finite)
from ..core.plan import ALPHA, BASE, FOG_INPUTS, base_numbers, chains, fog_numbers, numbers, tracked_holder
from ..core.sockets import S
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


def _product(terms: Sequence[tuple[bpy.types.ID, str, float]], channel: int) -> Driven:
    """The product of ``(id, property path, default)`` terms, one channel."""
    names = "abcdefgh"
    variables = []
    for name, (owner, path, default) in zip(names, terms):
        index = "" if channel < 0 else f"[{channel}]"
        current = owner.path_resolve(path)
        current = current[channel] if channel >= 0 else current
        variables.append(Variable(name, owner, path + index, finite(current, default)))
    return Driven("*".join(names[:len(variables)]), tuple(variables), math.prod(v.fallback for v in variables))


def material_numbers(key: MaterialKey, material: MaterialParams, lights: Sequence[LightParams],
                     scene: SceneParams, blender_material: bpy.types.Material, sources: dict) -> Values:
    """The plan's numbers for ``key`` (``core.plan.numbers``), each one whose
    source is animated a :class:`Driven` (which needs the Blender material
    and the lights' ``sources``: ``core.identity.LightSource``)."""
    values: Values = dict(numbers(key, material, lights, scene))
    by_name = {light.name: light for light in lights}
    mat_animated = set(material.animated)
    tracked = COLOR_MATERIAL.get(key.color_material, ())
    if key.base:
        values.update(_driven_base(material, scene, blender_material, tracked))
    if key.fog != "NONE" and scene.fog_varies:
        values.update(_driven_fog(key, scene))
    if material.alpha_animated:  # the numbers the tree has: no alpha where glColor's or the texture's is read
        alpha, reference = values.get((ALPHA, 1)), values.get((ALPHA, 2))
        if isinstance(alpha, (int, float)):
            values[(ALPHA, 1)] = Driven("min(max(a,0),1)", (
                Variable("a", blender_material, "fixed_function.alpha", alpha),), alpha)
        if isinstance(reference, (int, float)):
            values[(ALPHA, 2)] = Driven("-min(max(r,0),1)", (
                Variable("r", blender_material, "fixed_function.alpha_reference", -reference),), reference)
    primary, secondary = chains(key)
    for holder, lk in primary + secondary:
        light = by_name[lk.name]
        animated = mat_animated | set(light.animated)
        if not animated:
            continue
        data = sources[lk.name].obj.data
        for term, name, present in (("diffuse", S.DIFFUSE, lk.diffuse), ("specular", S.SPECULAR, lk.specular),
                                    ("ambient", S.AMBIENT, lk.ambient)):
            if not present:
                continue
            if term in tracked:  # the light's colour alone: the current colour multiplies it per point
                if term in light.animated and not (term == "specular" and material.model == "LAMBERT"):
                    values[(tracked_holder(holder, term), 1)] = tuple(
                        _product(((data, f"fixed_function.{term}", 0.0), (data, "color", 1.0)), c) for c in range(3))
            elif term in animated:
                terms = ((blender_material, f"fixed_function.{term}", 0.0), (data, f"fixed_function.{term}", 0.0),
                         (data, "color", 1.0))
                values[(holder, name)] = tuple(_product(terms, c) for c in range(3))

        def number(owner, path: str, channel: str, name: str, holder: str = holder,
                   animated: set[str] = animated) -> None:  # this light's, bound as it is defined
            if channel in animated:
                plain = cast(float, values[(holder, name)])  # numbers() gave it: not driven yet
                values[(holder, name)] = _product(((owner, path, plain),), -1)

        if lk.specular:
            number(blender_material, "fixed_function.shininess", "shininess", S.SHININESS)
        if lk.attenuation:
            for path, name in (("constant_attenuation", S.CONSTANT), ("linear_attenuation", S.LINEAR),
                               ("quadratic_attenuation", S.QUADRATIC)):
                number(data, f"fixed_function.{path}", "attenuation", name)
        if lk.spot and "spot" in animated:
            values[(holder, S.COS_CUTOFF)] = Driven("cos(min(s/2,1.5707963267948966))", (
                Variable("s", data, "spot_size", light.spot_cutoff * 2.0),), light.spot_cos_cutoff)
            number(data, "fixed_function.spot_exponent", "spot", S.EXPONENT)
    return values


def _driven_base(material: MaterialParams, scene: SceneParams, blender_material: bpy.types.Material,
                 tracked: tuple[str, ...]) -> Values:
    """The base numbers (``core.plan.base_numbers``) as drivers where the
    global ambient varies or the material's ambient or emission is
    animated; nothing otherwise (the constants stand)."""
    if not (scene.ambient_varies or {"ambient", "emission"} & set(material.animated)):
        return {}
    constants = base_numbers(material, scene, tracked)

    def var(name: str, channel: int) -> Variable:
        if name == "g":
            return Variable("g", None, f"fixed_function.global_ambient[{channel}]", scene.global_ambient[channel])
        term = {"e": "emission", "a": "ambient"}[name]
        return Variable(name, blender_material, f"fixed_function.{term}[{channel}]", getattr(material, term)[channel])

    expressions = ({(BASE, 1): "g", (BASE, 2): "e"} if "ambient" in tracked else
                   {(BASE, 2): "a*g"} if "emission" in tracked else {(BASE, 1): "e+a*g"})
    driven: Values = {}
    for key, expression in expressions.items():
        names = sorted(set(expression) & {"e", "a", "g"})
        driven[key] = tuple(Driven(expression, tuple(var(n, c) for n in names), constants[key][c]) for c in range(3))
    return driven


def _driven_fog(key: MaterialKey, scene: SceneParams) -> Values:
    """The fog's numbers (``core.plan.fog_numbers``) as drivers reading the
    rendering scene's fog settings, where they are keyframed or differ
    between the scenes sharing the material."""
    constants = fog_numbers(key, scene)

    def var(name: str, path: str, fallback: float) -> Variable:
        return Variable(name, None, "fixed_function." + path, fallback)

    at = {name: (name, FOG_INPUTS[name]) for name in FOG_INPUTS}
    driven: Values = {at[S.FOG_COLOR]: tuple(
        Driven("c", (var("c", f"fog_color[{i}]", scene.fog_color[i]),), constants[at[S.FOG_COLOR]][i])
        for i in range(3))}
    if key.fog == "LINEAR":
        start, end = var("s", "fog_start", scene.fog_start), var("e", "fog_end", scene.fog_end)
        driven[at[S.FOG_END]] = Driven("min(max(e,-1e30),1e30)", (end,), constants[at[S.FOG_END]])
        # start = end: the step's scale (core.lighting.FOG_STEP_SCALE), no division by zero
        driven[at[S.FOG_SCALE]] = Driven(f"1/(e-s) if e!=s else {FOG_STEP_SCALE:g}", (end, start),
                                           constants[at[S.FOG_SCALE]])
    else:
        driven[at[S.FOG_DENSITY]] = Driven("max(d,0)", (var("d", "fog_density", scene.fog_density),),
                                             constants[at[S.FOG_DENSITY]])
    return driven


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


_ID_TYPES = {"Material": "MATERIAL", "Scene": "SCENE"}
_ID_TYPES.update({name: "LIGHT" for name in ("PointLight", "SpotLight", "SunLight", "AreaLight", "Light")})


def _driver_spec(driver: bpy.types.Driver) -> tuple:
    return (driver.expression, tuple(
        (v.name, v.targets[0].id.name_full if v.type == "SINGLE_PROP" and v.targets[0].id is not None else "",
         type(v.targets[0].id).__name__ if v.type == "SINGLE_PROP" else "NoneType", v.targets[0].data_path)
        for v in driver.variables))

"""Each number the lighting reads, as one small expression over named sources.

A number of the plan (a colour product, an attenuation coefficient, the
spot's cutoff cosine, the fog's scale...) is stated once, as an
:class:`Expr` over :class:`Field` s of the GL state (the material's
diffuse colour, a light's, the scene's global ambient: ``core.lighting``'s
parameters), and each field once, in :data:`FIELDS`, over the Blender
properties it is read from (:class:`Prop`: of the material, the light, the
rendering scene, or the light object's ray visibility).  Python evaluates
an expression (:func:`evaluate`: ``core.plan.numbers`` for the node trees,
the OSL shader and the engine's uniforms; ``scene_state`` for the
parameters themselves), and the node trees' drivers are written from the
same expression (:func:`expand` then :func:`driver_text`: a simple
expression, no Python), so what a driver computes each frame is what the
sync would write.

Adding a number is one row: its field here (if it reads a new property)
and its expression in ``core.plan.number_expressions``; the drivers follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

#: Who a property belongs to: the Blender material, the light's data, the
#: rendering scene (a driver's Active Scene) and the light object (its ray
#: visibility).
OWNERS = ("material", "light", "scene", "visibility")

#: A number: a float, or an RGB.
Value = float | tuple[float, ...]


class Expr:
    """An expression: :class:`Const`, :class:`Prop`, :class:`Field` or
    :class:`Apply`; built with Python's operators and :func:`call`."""

    def __mul__(self, other: "Expr | float") -> "Apply":
        return Apply("mul", (self, lift(other)))

    def __add__(self, other: "Expr | float") -> "Apply":
        return Apply("add", (self, lift(other)))

    def __sub__(self, other: "Expr | float") -> "Apply":
        return Apply("sub", (self, lift(other)))

    def __truediv__(self, other: "Expr | float") -> "Apply":
        return Apply("div", (self, lift(other)))

    def __neg__(self) -> "Apply":
        return Apply("neg", (self,))


@dataclass(frozen=True, eq=True)
class Const(Expr):
    """A constant: a float, or an RGB (the same in every channel's driver
    but its own)."""

    value: float | tuple[float, ...]


@dataclass(frozen=True, eq=True)
class Prop(Expr):
    """A Blender property of ``owner`` (of :data:`OWNERS`) at RNA ``path``,
    ``size`` channels; read as ``default`` where it is not finite and as
    ``minimum`` where below it (a driver reads it as it is, clamped the
    same way)."""

    owner: str
    path: str
    default: float
    size: int = 1
    minimum: float | None = None


@dataclass(frozen=True, eq=True)
class Field(Expr):
    """A field of the GL state (``core.lighting``'s MaterialParams,
    LightParams or SceneParams by ``owner``), read as ``default`` where it
    is not finite; :data:`FIELDS` says how Blender's properties make it."""

    owner: str
    name: str
    default: float = 0.0


@dataclass(frozen=True, eq=True)
class Apply(Expr):
    """``function`` (of :data:`FUNCTIONS`) of ``args``."""

    function: str
    args: tuple[Expr, ...]


def lift(value: "Expr | float | tuple[float, ...]") -> Expr:
    return value if isinstance(value, Expr) else Const(value)


def call(function: str, *args: "Expr | float") -> Apply:
    return Apply(function, tuple(lift(a) for a in args))


def clamp(value: Expr, low: float, high: float) -> Apply:
    return call("min", call("max", value, low), high)


#: GL_LINEAR fog's scale where start = end (GL divides by zero there):
#: large enough that f = clamp((end - c) scale) is the limit of GL's ramp
#: as start approaches end, a step (1 nearer than end, 0 from end on), and
#: finite in float32, so no NaN anywhere.  Mesa has answers of its own:
#: swrast takes the scale as 1 (f = clamp(end - c)), and llvmpipe's image
#: differs from that too (by 0.27 on the fog tests' sphere), so start =
#: end is not compared with Mesa.
FOG_STEP_SCALE = 1e30


def _fog_scale(start: float, end: float) -> float:
    if end == start:
        return FOG_STEP_SCALE
    return min(max(1.0 / (end - start), -FOG_STEP_SCALE), FOG_STEP_SCALE)


@dataclass(frozen=True)
class Function:
    """A function's Python form and its driver form: ``template`` with the
    arguments' texts; ``precedence`` binds as Python's operators do (an
    argument that binds less tightly is put in parentheses)."""

    python: Callable[..., float]
    template: str
    precedence: int


ATOM = 9
FUNCTIONS: dict[str, Function] = {
    "add": Function(lambda a, b: a + b, "{0}+{1}", 1),
    "sub": Function(lambda a, b: a - b, "{0}-{1}", 1),
    "mul": Function(lambda a, b: a * b, "{0}*{1}", 2),
    "div": Function(lambda a, b: a / b, "{0}/{1}", 2),
    "neg": Function(lambda a: -a, "-{0}", 3),
    "min": Function(min, "min({0},{1})", ATOM),
    "max": Function(max, "max({0},{1})", ATOM),
    "cos": Function(math.cos, "cos({0})", ATOM),
    # 1 / (end - start), FOG_STEP_SCALE where they are equal, within +-FOG_STEP_SCALE
    "fog_scale": Function(_fog_scale, f"min(max(1/({{1}}-{{0}}),-{FOG_STEP_SCALE:g}),{FOG_STEP_SCALE:g}) "
                                      f"if {{1}}!={{0}} else {FOG_STEP_SCALE:g}", 0),
}


def _colour(owner: str, path: str, default: float) -> Prop:
    return Prop(owner, path, default, size=3, minimum=0.0)


def _light_colour(term: str, default: float, rays: str) -> Expr:
    """Blender's light colour times the term's colour, times the object's
    ray visibility (without diffuse rays it lights no diffuse nor ambient
    term, without glossy rays no highlight, as in Cycles)."""
    return (_colour("light", "color", 1.0) * _colour("light", f"fixed_function.{term}", default)
            * Prop("visibility", f"visible_{rays}", 1.0))


def _positive(owner: str, name: str, default: float) -> Prop:
    return Prop(owner, f"fixed_function.{name}", default, minimum=0.0)


#: Each numeric field of the GL state, by owner and name, as Blender's
#: properties make it (``scene_state`` reads them through these).
FIELDS: dict[str, dict[str, Expr]] = {
    "material": {
        "ambient": _colour("material", "fixed_function.ambient", 0.2),
        "diffuse": _colour("material", "fixed_function.diffuse", 0.8),
        "specular": _colour("material", "fixed_function.specular", 0.0),
        "emission": _colour("material", "fixed_function.emission", 0.0),
        "shininess": _positive("material", "shininess", 0.0),
        "alpha": clamp(Prop("material", "fixed_function.alpha", 1.0), 0.0, 1.0),
        "alpha_reference": clamp(Prop("material", "fixed_function.alpha_reference", 0.0), 0.0, 1.0),
    },
    "light": {
        "ambient": _light_colour("ambient", 0.0, "diffuse"),
        "diffuse": _light_colour("diffuse", 1.0, "diffuse"),
        "specular": _light_colour("specular", 1.0, "glossy"),
        "constant_attenuation": _positive("light", "constant_attenuation", 1.0),
        "linear_attenuation": _positive("light", "linear_attenuation", 0.0),
        "quadratic_attenuation": _positive("light", "quadratic_attenuation", 0.0),
        # GL's cutoff is half Blender's cone (a spot's: every other light's is pi)
        "spot_cutoff": clamp(Prop("light", "spot_size", math.radians(45.0)), 0.0, math.pi) / 2.0,
        "spot_exponent": _positive("light", "spot_exponent", 0.0),
    },
    "scene": {
        "global_ambient": _colour("scene", "fixed_function.global_ambient", 0.2),
        "fog_color": _colour("scene", "fixed_function.fog_color", 0.0),
        "fog_density": _positive("scene", "fog_density", 1.0),
        "fog_start": Prop("scene", "fixed_function.fog_start", 0.0),
        "fog_end": Prop("scene", "fixed_function.fog_end", 1.0),
    },
}


def product(term: str) -> Expr:
    """GL's precomputed colour product of a light's ``term`` (ambient,
    diffuse, specular) in a material: the material's colour times the
    light's."""
    return Field("material", term) * Field("light", term)


#: Emission plus the material's share of the global ambient light.
BASE_COLOUR = Field("material", "emission") + Field("material", "ambient") * Field("scene", "global_ambient")


def params_reader(material: object = None, light: object = None, scene: object = None) -> "Reader":
    """A reader of :class:`Field` s from ``core.lighting``'s parameters."""
    owners = {"material": material, "light": light, "scene": scene}

    def read(expr: Expr) -> Value:
        if not isinstance(expr, Field):
            raise ValueError(f"the parameters hold fields, not {expr!r}")
        value = getattr(owners[expr.owner], expr.name)
        return read_field(expr, tuple(value) if isinstance(value, (tuple, list)) else value)
    return read


def _finite(value: float, default: float) -> float:
    value = float(value)
    return value if math.isfinite(value) else default


def read_prop(prop: Prop, raw: Value) -> Value:
    """A property's value as the lighting reads it: non-finite as its
    default, below its minimum as the minimum."""
    def one(v: float) -> float:
        v = _finite(v, prop.default)
        return v if prop.minimum is None else max(prop.minimum, v)
    if not isinstance(raw, tuple):
        return one(raw)
    return one(raw[0]) if prop.size == 1 else tuple(one(v) for v in raw[:prop.size])


def read_field(field: Field, value: Value) -> Value:
    """A field's value as an expression reads it (non-finite as its default)."""
    if isinstance(value, tuple):
        return tuple(_finite(v, field.default) for v in value)
    return _finite(value, field.default)


Reader = Callable[[Expr], Value]


def evaluate(expr: Expr, read: Reader) -> Value:
    """``expr``'s value, ``read`` giving each :class:`Prop` or :class:`Field`
    (through :func:`read_prop` or :func:`read_field`); an RGB where any
    argument is one, computed channel by channel."""
    if isinstance(expr, Const):
        return expr.value
    if isinstance(expr, (Prop, Field)):
        return read(expr)
    assert isinstance(expr, Apply)
    args = [evaluate(a, read) for a in expr.args]
    python = FUNCTIONS[expr.function].python
    size = max((len(a) for a in args if isinstance(a, tuple)), default=0)
    if not size:
        return float(python(*args))
    return tuple(float(python(*(a[c] if isinstance(a, tuple) else a for a in args))) for c in range(size))


def expand(expr: Expr) -> Expr:
    """``expr`` with each :class:`Field` replaced by its definition over
    Blender's properties (:data:`FIELDS`): what a driver computes."""
    if isinstance(expr, Field):
        return FIELDS[expr.owner][expr.name]
    if isinstance(expr, Apply):
        return Apply(expr.function, tuple(expand(a) for a in expr.args))
    return expr


def props(expr: Expr) -> list[Prop]:
    """The properties ``expr`` reads, each once, in order."""
    found: list[Prop] = []
    if isinstance(expr, Prop):
        found.append(expr)
    elif isinstance(expr, Field):
        found.extend(props(FIELDS[expr.owner][expr.name]))
    elif isinstance(expr, Apply):
        for arg in expr.args:
            found.extend(p for p in props(arg) if p not in found)
    return found


def is_colour(expr: Expr) -> bool:
    """Whether ``expr`` is an RGB (it reads a colour, or is one)."""
    if isinstance(expr, Const):
        return isinstance(expr.value, tuple)
    if isinstance(expr, Prop):
        return expr.size > 1
    if isinstance(expr, Field):
        return is_colour(FIELDS[expr.owner][expr.name])
    assert isinstance(expr, Apply)
    return any(is_colour(a) for a in expr.args)


def driver_text(expr: Expr, names: Mapping[Prop, str], channel: int = -1) -> str:
    """``expr`` (with no :class:`Field`: :func:`expand`) as a driver's
    simple expression for one ``channel`` (-1: a float), each property by
    its variable's name in ``names`` (the variable reads that channel)."""
    def name(leaf: Expr) -> str:
        if isinstance(leaf, Field):
            raise ValueError(f"a driver reads properties, not the field {leaf.owner}.{leaf.name}: expand it first")
        assert isinstance(leaf, Prop)
        return names[leaf]
    return _text(expr, name, channel)[0]


def text(expr: Expr) -> str:
    """``expr`` as the plan states it, fields by owner and name
    (``material.diffuse*light.diffuse``), properties by owner and path."""
    def name(leaf: Expr) -> str:
        if isinstance(leaf, Field):
            return f"{leaf.owner}.{leaf.name}"
        assert isinstance(leaf, Prop)
        return f"{leaf.owner}.{leaf.path}"
    return _text(expr, name, 0)[0]


def _text(expr: Expr, name: Callable[[Expr], str], channel: int) -> tuple[str, int]:
    if isinstance(expr, Const):
        value = expr.value[channel] if isinstance(expr.value, tuple) else expr.value
        written = repr(float(value)).removesuffix(".0") if float(value).is_integer() else repr(float(value))
        return written, ATOM if value >= 0 else 3
    if isinstance(expr, Field):
        return name(expr), ATOM
    if isinstance(expr, Prop):
        return (name(expr), ATOM) if expr.minimum is None else (f"max({name(expr)},{expr.minimum:g})", ATOM)
    assert isinstance(expr, Apply)
    function = FUNCTIONS[expr.function]
    # a call's arguments stand apart (none need parentheses); the arguments of a form that is
    # not one (fog_scale's) must be atoms
    needs = 0 if function.precedence == ATOM else ATOM if function.precedence == 0 else function.precedence
    texts = []
    for index, arg in enumerate(expr.args):
        written, precedence = _text(arg, name, channel)
        # a right operand as tight as its operator keeps its own order: a-(b-c), a*(b*c) (floats do not
        # associate)
        if precedence < needs or (index > 0 and precedence == needs < ATOM):
            written = f"({written})"
        texts.append(written)
    return function.template.format(*texts), function.precedence

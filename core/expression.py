"""Each number the lighting reads, as one small expression over named sources.

A number of the plan (a colour product, an attenuation coefficient, the
spot's cutoff cosine, the fog's scale...) is stated once, as an
:class:`Expr` over :class:`Field` s of the GL state (the material's
diffuse colour, a light's, the scene's global ambient: ``core.lighting``'s
parameters), and each field once, in :data:`FIELDS`, over the Blender
properties it is read from (:class:`Prop`: of the material, the light, the
rendering scene, or the light object's ray visibility).  Python evaluates
them (:func:`evaluate_fields`: ``core.plan.numbers`` for the node trees,
the OSL shader and the engine's uniforms; :func:`properties_function`:
``scene_state``, for the parameters themselves), and the node trees'
drivers are written from the same expressions (:func:`expand` then
:func:`driver_text`: a simple expression, no Python).  Python runs the
very text a driver runs (simple expressions are Python), compiled once, so
what a driver computes each frame is what the sync would write.

Adding a number is one row: its field here (if it reads a new property)
and its expression in ``core.plan.number_expressions``; the drivers follow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache, partial
from typing import Any, Callable, Literal, Mapping, cast

#: Who a property belongs to: the Blender material, the light's data, the
#: rendering scene (a driver's Active Scene) and the light object (its ray
#: visibility).
Owner = Literal["material", "light", "scene", "visibility"]
#: Whose parameters a field is (``core.lighting``'s MaterialParams,
#: LightParams, SceneParams).
FieldOwner = Literal["material", "light", "scene"]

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
    """A Blender property of ``owner`` (:data:`Owner`) at RNA ``path``,
    ``size`` channels; read as ``default`` where it is not finite and as
    ``minimum`` where below it (a driver reads it as it is, clamped the
    same way)."""

    owner: Owner
    path: str
    default: float
    size: int = 1
    minimum: float | None = None


@dataclass(frozen=True, eq=True)
class Field(Expr):
    """A field of the GL state (``core.lighting``'s MaterialParams,
    LightParams or SceneParams by ``owner``), read as ``default`` where it
    is not finite (None: as it is, the parameters being finite where
    Blender's data made them); :data:`FIELDS` says how Blender's
    properties make it."""

    owner: FieldOwner
    name: str
    default: float | None = None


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


@dataclass(frozen=True)
class Function:
    """A function as text, which a driver and Python both run (the simple
    expressions drivers take are Python): ``template`` with the arguments'
    texts; ``precedence`` binds as Python's operators do (an argument that
    binds less tightly is put in parentheses)."""

    template: str
    precedence: int


ATOM = 9
FUNCTIONS: dict[str, Function] = {
    "add": Function("{0}+{1}", 1),
    "sub": Function("{0}-{1}", 1),
    "mul": Function("{0}*{1}", 2),
    "div": Function("{0}/{1}", 2),
    "neg": Function("-{0}", 3),
    "min": Function("min({0},{1})", ATOM),
    "max": Function("max({0},{1})", ATOM),
    "cos": Function("cos({0})", ATOM),
    # 1 / (end - start), FOG_STEP_SCALE where they are equal, within +-FOG_STEP_SCALE
    "fog_scale": Function(f"min(max(1/({{1}}-{{0}}),-{FOG_STEP_SCALE:g}),{FOG_STEP_SCALE:g}) "
                          f"if {{1}}!={{0}} else {FOG_STEP_SCALE:g}", 0),
}


def _colour(owner: Owner, path: str, default: float) -> Prop:
    return Prop(owner, path, default, size=3, minimum=0.0)


def _light_colour(term: str, default: float, rays: str) -> Expr:
    """Blender's light colour times the term's colour, times the object's
    ray visibility (without diffuse rays it lights no diffuse nor ambient
    term, without glossy rays no highlight, as in Cycles)."""
    return (_colour("light", "color", 1.0) * _colour("light", f"fixed_function.{term}", default)
            * Prop("visibility", f"visible_{rays}", 1.0))


def _positive(owner: Owner, name: str, default: float) -> Prop:
    return Prop(owner, f"fixed_function.{name}", default, minimum=0.0)


#: Each numeric field of the GL state, by owner and name, as Blender's
#: properties make it (``scene_state`` reads them through these).
FIELDS: dict[FieldOwner, dict[str, Expr]] = {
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


#: GL's precomputed colour product of a light's term (ambient, diffuse,
#: specular) in a material: the material's colour times the light's.
PRODUCTS: dict[str, Expr] = {term: Field("material", term) * Field("light", term)
                             for term in ("ambient", "diffuse", "specular")}


#: Emission plus the material's share of the global ambient light.
BASE_COLOUR = Field("material", "emission") + Field("material", "ambient") * Field("scene", "global_ambient")


def evaluate_fields(expr: Expr, material: object = None, light: object = None, scene: object = None) -> Value:
    """``expr`` (over :class:`Field` s) for ``core.lighting``'s parameters:
    each field is the owner's attribute of its name, non-finite channels
    read as its default; run as the text a driver runs (:func:`driver_text`),
    compiled once."""
    return fields_function(expr)(material, light, scene)


def fields_function(expr: Expr) -> Callable[[object, object, object], Value]:
    """:func:`evaluate_fields` of ``expr`` as a function of the material,
    light and scene parameters (compiled once: for the callers that run it
    for every material and light)."""
    return _compiled(expr)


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


def _field_read(name: str, field: Field) -> str:
    """The compiled line reading ``field`` into ``name``."""
    read = f"{field.owner}.{field.name}"
    if field.default is None:
        return f"    {name} = {read}\n" if is_colour(field) else f"    {name} = float({read})\n"
    if is_colour(field):
        return f"    {name} = finite({read}, {field.default!r})\n"
    return f"    {name} = float({read})\n    if not isfinite({name}):\n        {name} = {field.default!r}\n"


def _finite_field(value: Any, default: float) -> Value:
    """A field's value as an expression reads it: non-finite as ``default``."""
    if isinstance(value, (tuple, list)):
        if all(map(math.isfinite, value)):
            return value if isinstance(value, tuple) else tuple(value)
        return tuple(v if math.isfinite(v) else default for v in value)
    value = float(value)
    return value if math.isfinite(value) else default


#: compiled functions by the expression's identity (quick), and by its value
_COMPILED: dict[int, tuple[Expr, Callable[..., Value]]] = {}
_COMPILED_BY_VALUE: dict[Expr, Callable[..., Value]] = {}
_COMPILED_MOST = 8192


def _compiled(expr: Expr) -> Callable[..., Value]:
    """``expr`` as a Python function of the material, light and scene
    parameters its fields are read from; its body the text a driver of
    each channel runs (:func:`driver_text`: the simple expressions drivers
    take are Python)."""
    found = _COMPILED.get(id(expr))
    if found is not None and found[0] is expr:
        return found[1]
    function = _COMPILED_BY_VALUE.get(expr)
    if function is None:
        leaves: list[Expr] = []

        def name(leaf: Expr) -> str:
            if leaf not in leaves:
                leaves.append(leaf)
            return f"r{leaves.index(leaf)}"
        if is_colour(expr):
            def channel_name(leaf: Expr, channel: int) -> str:  # a colour leaf: read once, indexed per channel
                return f"{name(leaf)}[{channel}]" if is_colour(leaf) else name(leaf)
            texts = [_text(expr, partial(channel_name, channel=c), c, python=True)[0] for c in range(3)]
            body = "(" + ", ".join(texts) + ")"
        else:
            body = _text(expr, name, -1, python=True)[0]
        if not all(isinstance(leaf, Field) for leaf in leaves):
            raise ValueError(f"the parameters hold fields, not the properties of {expr!r}")
        reads = "".join(_field_read(f"r{i}", cast(Field, leaf)) for i, leaf in enumerate(leaves))
        namespace: dict = {"finite": _finite_field, "isfinite": math.isfinite, "min": min, "max": max, "cos": math.cos}
        exec(f"def value(material, light, scene):\n{reads}    return {body}\n", namespace)  # the text made here
        function = namespace["value"]
        _COMPILED_BY_VALUE[expr] = function
    if len(_COMPILED) >= _COMPILED_MOST:  # each key's expressions are new objects: keep it bounded
        _COMPILED.clear()
    _COMPILED[id(expr)] = (expr, function)
    return function


def properties_function(owner: FieldOwner, names: tuple[str, ...]) -> Callable[..., dict[str, Value]]:
    """A function of Blender's data (keywords by :data:`Owner`: the
    material, the light, the scene, the light object) giving the fields
    ``names`` of ``owner`` (:data:`FIELDS`), each property read once as
    :func:`read_prop` reads it: what ``scene_state`` makes the parameters
    from, compiled once per table."""
    return _properties_function(owner, names)


@lru_cache(maxsize=None)
def _properties_function(owner: FieldOwner, names: tuple[str, ...]) -> Callable[..., dict[str, Value]]:
    leaves: list[Prop] = []

    def name(leaf: Expr) -> str:
        assert isinstance(leaf, Prop)
        if leaf not in leaves:
            leaves.append(leaf)
        return f"r{leaves.index(leaf)}"

    def channel_name(leaf: Expr, channel: int) -> str:
        return f"{name(leaf)}[{channel}]" if is_colour(leaf) else name(leaf)
    bodies = []
    for field in names:
        expr = FIELDS[owner][field]
        if is_colour(expr):
            texts = [_text(expr, partial(channel_name, channel=c), c, python=True)[0] for c in range(3)]
            bodies.append(f"{field!r}: (" + ", ".join(texts) + ")")
        else:
            bodies.append(f"{field!r}: " + _text(expr, name, -1, python=True)[0])
    lines = []
    for i, prop in enumerate(leaves):
        read = f"{prop.owner}.{prop.path}"
        if prop.size > 1:  # read_prop's rule, channel by channel
            lines.append(f"    r{i} = tuple({read})")
            channels = []
            for c in range(prop.size):
                value = f"r{i}[{c}] if isfinite(r{i}[{c}]) else {prop.default!r}"
                channels.append(f"max({prop.minimum!r}, {value})" if prop.minimum is not None else f"({value})")
            lines.append(f"    r{i} = (" + ", ".join(channels) + ")")
        else:
            lines.append(f"    r{i} = float({read})")
            lines.append(f"    if not isfinite(r{i}):\n        r{i} = {prop.default!r}")
            if prop.minimum is not None:
                lines.append(f"    r{i} = max({prop.minimum!r}, r{i})")
    source = ("def value(material=None, light=None, scene=None, visibility=None):\n" + "\n".join(lines)
              + "\n    return {" + ", ".join(bodies) + "}\n")
    namespace: dict = {"isfinite": math.isfinite, "min": min, "max": max, "cos": math.cos}
    exec(source, namespace)  # the text made here, above
    return namespace["value"]


def expand(expr: Expr) -> Expr:
    """``expr`` with each :class:`Field` replaced by its definition over
    Blender's properties (:data:`FIELDS`): what a driver computes."""
    if isinstance(expr, Field):
        return FIELDS[expr.owner][expr.name]
    if isinstance(expr, Apply):
        return Apply(expr.function, tuple(expand(a) for a in expr.args))
    return expr


def field_props(owner: FieldOwner, name: str) -> tuple[Prop, ...]:
    """The properties the field ``owner.name`` reads (:func:`props` of its definition)."""
    return _FIELD_PROPS[owner][name]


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
    written = _text(expr, name, channel)[0]
    if len(written) > DRIVER_EXPRESSION_MOST:
        raise ValueError(f"a driver holds {DRIVER_EXPRESSION_MOST} characters, not the {len(written)} of {written!r}")
    return written


#: The most characters a driver's expression holds (Blender's
#: ``ChannelDriver.expression``: 256 bytes with the terminator).
DRIVER_EXPRESSION_MOST = 255


def text(expr: Expr) -> str:
    """``expr`` as the plan states it, fields by owner and name
    (``material.diffuse*light.diffuse``), properties by owner and path."""
    def name(leaf: Expr) -> str:
        if isinstance(leaf, Field):
            return f"{leaf.owner}.{leaf.name}"
        assert isinstance(leaf, Prop)
        return f"{leaf.owner}.{leaf.path}"
    return _text(expr, name, 0)[0]


def _text(expr: Expr, name: Callable[[Expr], str], channel: int, python: bool = False) -> tuple[str, int]:
    """The text of ``expr`` and how tightly it binds; ``python``: with
    every constant a float (Python's 2 is an int, which min and max keep)."""
    if isinstance(expr, Const):
        value = float(expr.value[channel] if isinstance(expr.value, tuple) else expr.value)
        written = repr(value).removesuffix(".0") if value.is_integer() and not python else repr(value)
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
        written, precedence = _text(arg, name, channel, python)
        # a right operand as tight as its operator keeps its own order: a-(b-c), a*(b*c) (floats do not
        # associate)
        if precedence < needs or (index > 0 and precedence == needs < ATOM):
            written = f"({written})"
        texts.append(written)
    return function.template.format(*texts), function.precedence


_FIELD_PROPS = {owner: {name: tuple(props(expr)) for name, expr in table.items()} for owner, table in FIELDS.items()}

"""The lighting program of a state key: one description for every backend.

Mesa's fixed-function vertex program (``ffvertex_prog.c``) builds, from a
state key of structural bits, one program holding only the terms the key
needs, with the values they share computed once.  Here the same happens in
two steps.  :func:`light_program` gives the instructions of one light's
term for a light *signature* (``LightKey.signature``), and
:func:`material_program` a material's whole program for its
:class:`MaterialKey`: the shared values (view vector, mirrored view), each
light as a *call* of its signature's program, the base colour, clamping,
the texture environment (:func:`texture_program`) and the separate
specular sum.  Every backend (the per-pixel node trees, the OSL shader, the
per-vertex Geometry Nodes groups, the render engine's GLSL) emits these
instructions through a small table of primitives of its own; none writes
the equation itself.  :func:`evaluate` runs a program in NumPy, the
primitive table every other one must agree with.

The numbers a program reads (colour products, attenuation, the spot's
cutoff and exponent, the base colour) are inputs, listed by
:func:`numbers` as (holder, name): the *holder* is the part of the plan a
number belongs to (a light's "L0", "Base", "Alpha", a fog number), the node
of the tree that carries it, the prefix of its OSL and GLSL parameter.
Changing one never changes a program.

The rules at the edges are stated once, here, and every backend follows
them because it emits these instructions:

* a zero vector normalises to zero (a light on the surface lights nothing
  but its ambient term);
* the diffuse term uses max(n.l, 0); the specular term exists only where
  n.l > 0 (Mesa's LIT instruction) and raises max(cos, 0);
* ``pow`` has 0^0 = 1 (C's powf, GL's shininess 0 gives a flat highlight);
* a spot lights where cos >= cos(cutoff), the edge inside the cone (Mesa
  zeroes the spot factor only below the cutoff), and raises cos itself,
  which is at least cos(cutoff) >= 0 wherever it is selected;
* the attenuation denominator kc + kl d + kq d^2 is floored at
  :data:`ATTENUATION_FLOOR`, so kc = kl = kq = 0 stays finite.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache
from typing import Any, Callable, Final, Literal, Mapping, NamedTuple, Sequence

import numpy as np

from . import expression
from .expression import BASE_COLOUR, PRODUCTS, Const, Expr, Field, FieldOwner, call, clamp
from .identity import LightRef
from .lighting import (ALPHA_BLENDS, ATTENUATION_FLOOR, COLOR_MATERIAL, LightKey, LightParams, MaterialKey,
                       MaterialParams, SceneParams, light_frame)
from .sockets import S

#: What a value is: an input's, an instruction's result, an output's.
ValueType = Literal["float", "vector", "color"]
FLOAT: Final = "float"
VECTOR: Final = "vector"
COLOR: Final = "color"
#: Who supplies an input (:class:`Input`).
Role = Literal["surface", "frame", "number"]

#: The primitives, with the type of their result ("a": the first
#: argument's, "b": the second's).  A backend implements each one.
PRIMITIVES: dict[str, ValueType | Literal["a", "b", ""]] = {
    "add": "a",        # a + b (same types)
    "sub": "a",        # a - b
    "mul": "a",        # a * b, per channel for vectors
    "scale": "a",      # vector a times float b
    "madd": "a",       # a * b + c; b a float or of a's type, c of a's type
    "div": FLOAT,      # a / b
    "max": "a",        # per channel
    "min": "a",
    "dot": FLOAT,
    "length": FLOAT,
    "normalize": VECTOR,  # a zero vector gives zero
    "reflect": VECTOR,    # reflect(i, n) = i - 2 (n.i) n
    "pow": FLOAT,      # a ** b with 0^0 = 1 (a >= 0 wherever the result is used)
    "gt": FLOAT,       # 1.0 where a > b, else 0.0
    "ge": FLOAT,       # 1.0 where a >= b, else 0.0
    "select": "b",     # b where a (a 0/1 from gt or ge) is 1, else zero of b's type
    "clamp01": "a",    # per channel into [0, 1] (a NaN channel gives 1, as Cycles' min then max)
    "call": "",        # a sub-program: args (program, ((input, value), ...)); as a value, its first output
    "part": "",        # args (a call, an output name): that output of the call
}

Arg = Any  # a value name (str), a float, or a 3-tuple constant


@dataclass(frozen=True)
class Input:
    """A program input: ``role`` says who supplies it.  *surface*: the
    point being lit (position, normal, view vectors, the colour a light
    adds to, the current colour); *frame*: where the light is (its
    position, the direction to it, its axis); *number*: a per-light or
    per-material number of :func:`numbers` (written at sync, driven, or a
    uniform)."""

    name: str
    type: ValueType
    role: Role
    default: Any = None
    #: a material program's number or frame input: its (holder, name), where
    #: :func:`numbers` and the node trees' holders keep it
    number: tuple | None = None


@dataclass(frozen=True)
class Op:
    """One instruction in SSA form: ``out = prim(*args)``, of type ``type``."""

    out: str
    prim: str
    args: tuple
    type: ValueType


@dataclass(frozen=True)
class Program:
    """Straight-line instructions over named inputs; ``outputs`` name the
    values the program gives, (name, value, type), the first its result."""

    name: str
    inputs: tuple[Input, ...]
    ops: tuple[Op, ...]
    outputs: tuple[tuple[str, Arg, ValueType], ...]

    @property
    def result(self) -> Arg:
        return self.outputs[0][1]

    @property
    def result_type(self) -> ValueType:
        return self.outputs[0][2]


class Builder:
    """Instructions with types inferred and identical ones shared (an
    expression computed once, however often the builder is asked for it)."""

    def __init__(self, name: str):
        self.name = name
        self.inputs: list[Input] = []
        self.ops: list[Op] = []
        self.types: dict[str, ValueType] = {}
        self._seen: dict[tuple, str] = {}
        self._calls: dict[str, Program] = {}

    def input(self, name: str, type_: ValueType, role: Role, default: Any = None) -> str:
        if name not in self.types:
            self.inputs.append(Input(name, type_, role, default))
            self.types[name] = type_
        return name

    def number(self, holder: str, name: str | int, type_: ValueType, role: Role = "number",
               default: Any = None) -> str:
        """The material's number (or frame) input ``name`` of ``holder``."""
        full = number_input(holder, name)
        if full not in self.types:
            self.inputs.append(Input(full, type_, role, default, (holder, name)))
            self.types[full] = type_
        return full

    def type_of(self, arg: Arg) -> ValueType:
        if isinstance(arg, str):
            return self.types[arg]
        return VECTOR if isinstance(arg, tuple) else FLOAT

    def op(self, prim: str, *args: Arg) -> str:
        key = (prim, args)
        if key in self._seen:
            return self._seen[key]
        rule = PRIMITIVES[prim]
        type_: ValueType
        if prim == "call":
            type_ = args[0].result_type
            self._calls[f"t{len(self.ops)}"] = args[0]
        elif prim == "part":
            type_ = next(t for name, _v, t in self._calls[args[0]].outputs if name == args[1])
        elif rule == "a" or rule == "b":
            type_ = self.type_of(args[0 if rule == "a" else 1])
        elif rule != "":
            type_ = rule
        else:
            raise ValueError(f"{prim!r} gives no value of its own")
        out = f"t{len(self.ops)}"
        self.ops.append(Op(out, prim, args, type_))
        self.types[out] = type_
        self._seen[key] = out
        return out

    def program(self, result: Arg, name: str = S.COLOR) -> Program:
        return self.outputs([(name, result)])

    def outputs(self, outputs: Sequence[tuple[str, Arg]]) -> Program:
        """The program giving ``outputs``; a constant 3-tuple is a colour."""
        return Program(self.name, tuple(self.inputs), tuple(self.ops),
                       tuple((name, value, COLOR if isinstance(value, tuple) else self.type_of(value))
                             for name, value in outputs))


def _accumulate(b: Builder, total: str | None, colour: str, factor: str | None) -> str:
    """total + colour * factor, as one multiply-add where it can be."""
    if total is None:
        return colour if factor is None else b.op("scale", colour, factor)
    return b.op("add", total, colour) if factor is None else b.op("madd", colour, factor, total)


# --------------------------------------------------------------------------
# The terms: each rule in one place, used by the light programs and by the
# standalone groups artists add from the Shader Editor's menu.


def attenuation(b: Builder, distance: str, constant: Arg, linear: Arg, quadratic: Arg) -> str:
    """The floored denominator kc + d (kl + d kq)."""
    return b.op("max", b.op("madd", b.op("madd", quadratic, distance, linear), distance, constant), ATTENUATION_FLOOR)


def spot_power(b: Builder, to_light: str, axis: Arg, exponent: Arg) -> tuple[str, str]:
    """The spot cosine's power and the cosine (``-l`` against the spot
    direction ``-axis``: l . axis)."""
    cosine = b.op("dot", to_light, axis)
    return b.op("pow", cosine, exponent), cosine


def specular_cosine(b: Builder, model: str, normal: str | None, to_light: str, view: str,
                    mirror: str | None) -> str:
    """(r . v) for Phong, through the shared mirrored view (r . v =
    reflect(-v, n) . l), or (n . h) for Blinn-Phong."""
    if model == "PHONG":
        return b.op("dot", mirror if mirror is not None else b.op("reflect", b.op("scale", view, -1.0), normal),
                    to_light)
    return b.op("dot", normal, b.op("normalize", b.op("add", to_light, view)))


def specular_strength(b: Builder, cosine: str, shininess: Arg, ndl: str | None) -> str:
    return b.op("select", b.op("gt", ndl, 0.0), b.op("pow", b.op("max", cosine, 0.0), shininess))


# --------------------------------------------------------------------------
# One light


#: The colours a light program adds to, front and back (two-sided lighting per vertex).
SIDES = (S.COLOR, S.BACK_COLOR)


@lru_cache(maxsize=1024)
def light_program(key: LightKey, gated: bool = False, sides: int = 1) -> Program:
    """The colour a light of signature ``key`` adds to ``Color``:
    ``Color + factor (ambient + diffuse max(n.l, 0) + specular s)``, with
    ``factor`` its attenuation, spot factor and (``gated``) its gate.
    With ``sides`` 2 it also adds the light to ``Back Color`` with the
    flipped normal (what the light's place decides is shared)."""
    key = key.signature
    b = Builder("light " + key.code + (" gated" if gated else "") + (" two-sided" if sides == 2 else ""))
    normal = b.input(S.NORMAL, VECTOR, "surface") if key.diffuse or key.specular else None
    normals = [normal]
    if sides == 2:
        normals.append(b.op("scale", normal, -1.0) if normal is not None else None)
    totals = [_light_body(b, key, gated, colour, n) for colour, n in zip(SIDES, normals)]
    return b.outputs(list(zip(SIDES, totals)))


def _light_body(b: Builder, key: LightKey, gated: bool, colour: str, normal: str | None) -> str:
    colour_in = b.input(colour, COLOR, "surface", (0.0, 0.0, 0.0))
    if key.positional:
        to_light = b.op("sub", b.input(S.LIGHT_POSITION, VECTOR, "frame"), b.input(S.POSITION, VECTOR, "surface"))
        direction = b.op("normalize", to_light)
    else:
        to_light, direction = None, b.input(S.TO_LIGHT, VECTOR, "frame")
    if key.spot:
        axis = b.input(S.AXIS, VECTOR, "frame")
        cutoff = b.input(S.COS_CUTOFF, FLOAT, "number", 0.0)
        exponent = b.input(S.EXPONENT, FLOAT, "number", 0.0)
    if key.attenuation:
        kc, kl, kq = (b.input(name, FLOAT, "number", default) for name, default in
                      ((S.CONSTANT, 1.0), (S.LINEAR, 0.0), (S.QUADRATIC, 0.0)))
    if key.specular:
        phong = key.model == "PHONG"
        view = b.input(S.MIRROR if phong else S.VIEW, VECTOR, "surface")
        shininess = b.input(S.SHININESS, FLOAT, "number", 0.0)
        specular = b.input(S.SPECULAR, COLOR, "number", (0.0, 0.0, 0.0))
    diffuse = b.input(S.DIFFUSE, COLOR, "number", (0.0, 0.0, 0.0)) if key.diffuse else None
    terms = b.input(S.AMBIENT, COLOR, "number", (0.0, 0.0, 0.0)) if key.ambient else None
    gate = b.input(S.GATE, FLOAT, "frame", 1.0) if gated else None

    ndl = b.op("dot", normal, direction) if normal is not None else None
    if diffuse is not None:
        terms = _accumulate(b, terms, diffuse, b.op("max", ndl, 0.0))
    if key.specular:
        # Phong's r . v is the shared mirrored view . l, the same for either side's normal
        cosine = b.op("dot", view, direction) if phong else specular_cosine(b, key.model, normal, direction, view, None)
        terms = _accumulate(b, terms, specular, specular_strength(b, cosine, shininess, ndl))
    factor = None
    if key.attenuation:
        denominator = attenuation(b, b.op("length", to_light), kc, kl, kq)
    if key.spot:
        power, cosine = spot_power(b, direction, axis, exponent)
        inside = b.op("ge", cosine, cutoff)
        factor = b.op("select", inside, b.op("div", power, denominator) if key.attenuation else power)
    elif key.attenuation:
        factor = b.op("div", 1.0, denominator)
    if gate is not None:
        factor = gate if factor is None else b.op("mul", factor, gate)
    if terms is None:
        return colour_in
    return b.op("add", colour_in, terms) if factor is None else b.op("madd", terms, factor, colour_in)


# --------------------------------------------------------------------------
# The texture environment (GL 2.1 table 3.22: RGB and RGBA textures)


def texture_program(mode: str, alpha: bool = False) -> Program:
    """The lit colour ``Color`` through GL's texture environment with the
    texture's colour and alpha, both clamped to [0, 1] as a GL texture
    holds them; with ``alpha`` also the clamped alpha itself (output
    ``Texture Alpha``), which the alpha test reads."""
    b = Builder("texture " + mode + (" alpha" if alpha else ""))
    lit = b.input(S.COLOR, COLOR, "surface", (1.0, 1.0, 1.0))
    ct = b.op("clamp01", b.input(S.TEXTURE_COLOR, COLOR, "surface", (1.0, 1.0, 1.0)))
    if mode == "MODULATE":
        out = b.op("mul", lit, ct)
    elif mode == "REPLACE":
        out = ct
    elif mode == "DECAL":
        at = b.op("clamp01", b.input(S.TEXTURE_ALPHA, FLOAT, "surface", 1.0))
        out = b.op("madd", b.op("sub", ct, lit), at, lit)
    elif mode == "ADD":
        out = b.op("add", lit, ct)
    else:
        raise ValueError(f"unknown texture mode {mode!r}")
    if alpha:
        at = b.op("clamp01", b.input(S.TEXTURE_ALPHA, FLOAT, "surface", 1.0))
        return b.outputs([(S.COLOR, out), (S.TEXTURE_ALPHA, at)])
    return b.program(out)


#: The texture modes whose fragment alpha is the texture's (REPLACE: At)
#: or has it as a factor (MODULATE and ADD: Af At); DECAL keeps Af.
TEXTURE_ALPHA_MODES = ("MODULATE", "REPLACE", "ADD")


def reads_alpha(key: MaterialKey) -> bool:
    """Whether ``key``'s program reads the fragment's alpha: an alpha test
    that decides something, or a blend whose factors read it."""
    return key.alpha_test not in ("NONE", "NEVER") or key.blend in ALPHA_BLENDS


def reads_texture_alpha(key: MaterialKey) -> bool:
    """Whether the fragment alpha ``key`` reads is the texture's or has it as a factor."""
    return reads_alpha(key) and key.texture in TEXTURE_ALPHA_MODES


def reads_current_alpha(key: MaterialKey) -> bool:
    """Whether the fragment alpha ``key`` reads is glColor's: GL_COLOR_MATERIAL
    tracking the diffuse colour sets its alpha too (REPLACE reads At alone)."""
    return (reads_alpha(key) and key.texture != "REPLACE"
            and "diffuse" in COLOR_MATERIAL.get(key.color_material, ()))


# --------------------------------------------------------------------------
# The groups artists add from the Shader Editor's menu, each one term


def _artist_light_vector() -> Program:
    b = Builder("FF Light Vector")
    to_light = b.op("sub", b.input(S.LIGHT_POSITION, VECTOR, "surface"), b.input(S.POSITION, VECTOR, "surface"))
    return b.outputs([(S.DIRECTION, b.op("normalize", to_light)), (S.DISTANCE, b.op("length", to_light))])


def _artist_attenuation() -> Program:
    b = Builder("FF Attenuation")
    distance = b.input(S.DISTANCE, FLOAT, "surface", 0.0)
    terms = [b.input(name, FLOAT, "number", default)
             for name, default in ((S.CONSTANT, 1.0), (S.LINEAR, 0.0), (S.QUADRATIC, 0.0))]
    return b.program(b.op("div", 1.0, attenuation(b, distance, *terms)), S.FACTOR)


def _artist_spotlight() -> Program:
    """The spot factor of a light shining along ``Spot Direction``; a
    cutoff cosine below 0 reads as 0 (GL's largest cone, 90 degrees)."""
    b = Builder("FF Spotlight")
    direction = b.input(S.DIRECTION, VECTOR, "surface")
    axis = b.op("scale", b.input(S.SPOT_DIRECTION, VECTOR, "surface"), -1.0)
    cutoff = b.op("max", b.input(S.COS_CUTOFF, FLOAT, "number", 0.0), 0.0)
    power, cosine = spot_power(b, direction, axis, b.input(S.EXPONENT, FLOAT, "number", 0.0))
    return b.program(b.op("select", b.op("ge", cosine, cutoff), power), S.FACTOR)


def _artist_lambert() -> Program:
    b = Builder("FF Lambert")
    ndl = b.op("dot", b.input(S.NORMAL, VECTOR, "surface"), b.input(S.DIRECTION, VECTOR, "surface"))
    return b.program(b.op("scale", b.input(S.COLOR, COLOR, "number", (1.0, 1.0, 1.0)), b.op("max", ndl, 0.0)))


def _artist_specular(model: str) -> Callable[[], Program]:
    def build() -> Program:
        b = Builder("FF Phong" if model == "PHONG" else "FF Blinn-Phong")
        normal, direction = b.input(S.NORMAL, VECTOR, "surface"), b.input(S.DIRECTION, VECTOR, "surface")
        view = b.input(S.VIEW, VECTOR, "surface")
        shininess = b.input(S.SHININESS, FLOAT, "number", 0.0)
        colour = b.input(S.COLOR, COLOR, "number", (1.0, 1.0, 1.0))
        cosine = specular_cosine(b, model, normal, direction, view, None)
        return b.program(b.op("scale", colour, specular_strength(b, cosine, shininess, b.op("dot", normal, direction))))
    return build


#: The standalone groups, by display name.
ARTIST_GROUPS: dict[str, Callable[[], Program]] = {
    "FF Light Vector": _artist_light_vector,
    "FF Attenuation": _artist_attenuation,
    "FF Spotlight": _artist_spotlight,
    "FF Lambert": _artist_lambert,
    "FF Phong": _artist_specular("PHONG"),
    "FF Blinn-Phong": _artist_specular("BLINN_PHONG"),
}


# --------------------------------------------------------------------------
# A material


#: The light input each tracked material colour (glColorMaterial) feeds.
TRACKED_INPUTS = {"ambient": S.AMBIENT, "diffuse": S.DIFFUSE, "specular": S.SPECULAR}
BASE = "Base"
#: What a material program computes: the displayed colour of a point lit
#: where it is shaded (SHADE); per vertex, the colour a vertex carries
#: (VERTEX: its primary sum, with the specular one unless kept apart) and
#: its specular sum kept apart (VERTEX_SPECULAR), each clamped on its own
#: as GL clamps vertex colours, then what a fragment makes of them
#: (FRAGMENT: the texture environment and the colour sum).
Stage = Literal["shade", "vertex", "vertex specular", "fragment"]
SHADE: Final = "shade"
VERTEX: Final = "vertex"
VERTEX_SPECULAR: Final = "vertex specular"
FRAGMENT: Final = "fragment"


def light_holder(index: int) -> str:
    return f"L{index}"


def tracked_holder(holder: str, term: str) -> str:
    """The holder of the number the current colour multiplies for a light's
    ``term`` colour (glColorMaterial)."""
    return f"{holder} {term}"


def number_input(holder: str, name: str | int) -> str:
    """The input name of the number in ``holder`` (its node's input ``name``):
    ("L0", "Diffuse") -> "L0 Diffuse", ("Base", 1) -> "Base 1"."""
    return f"{holder} {name}"


def chains(key: MaterialKey) -> tuple[list[tuple[str, LightKey]], list[tuple[str, LightKey]]]:
    """The lights of ``key`` by holder: one chain, or, with separate specular,
    their ambient and diffuse terms in one and their specular terms in a
    second (summed apart, added after the texture)."""
    if not key.separate_specular:
        return [(light_holder(i), lk) for i, lk in enumerate(key.lights)], []
    primary = [(light_holder(i), replace(lk, specular=False, model="")) for i, lk in enumerate(key.lights)
               if lk.ambient or lk.diffuse]
    secondary = [(f"S{i}", replace(lk, ambient=False, diffuse=False)) for i, lk in enumerate(key.lights)
                 if lk.specular]
    return primary, secondary


@dataclass(frozen=True)
class LightCall:
    """One light of a material program: its holder (where its numbers are),
    its key (``key.name`` is the light: what places it), its program, and
    the call instruction's output."""

    holder: str
    key: LightKey
    program: Program
    out: str

    @property
    def light(self) -> LightRef:
        return self.key.name


@dataclass(frozen=True)
class MaterialProgram:
    """A material's program for one stage, with its light calls in order."""

    key: MaterialKey
    stage: Stage
    program: Program
    lights: tuple[LightCall, ...] = ()


def material_program(key: MaterialKey, stage: Stage = SHADE, gated: Sequence[bool] = (),
                     sides: int = 1) -> MaterialProgram:
    """The program of a material with key ``key`` (built once per key and
    arguments, as Mesa caches its vertex programs by state key: programs
    are immutable, so the materials of one key share it).

    Its surface inputs: ``Position``; ``Normal``, the normal lighting uses
    (the front one, or the flipped one on a back face with two-sided
    lighting: who draws knows which side it is); ``Eye`` (the camera's
    position, a local viewer) or ``View Axis`` (the camera's backward
    axis); ``Current Color`` (glColor, clamped to [0, 1]) where a colour
    is tracked; ``Texture Color`` and ``Texture Alpha`` with a texture; and
    at the FRAGMENT stage ``Vertex Color`` and ``Vertex Specular``, the
    interpolated vertex colours.  Each light's place comes in as frame
    inputs named after its holder ("L0 Light Position"), its numbers as
    number inputs ("L0 Diffuse", :func:`numbers`).  At the VERTEX stages
    ``sides`` 2 gives the back colours too (outputs ``Color`` and ``Back
    Color``), lit with the flipped normal."""
    return _material_program(key, stage, tuple(gated) or (False,) * len(key.lights), sides)


@lru_cache(maxsize=1024)
def _material_program(key: MaterialKey, stage: Stage, gated: tuple[bool, ...], sides: int) -> MaterialProgram:
    gate_of = {lk.name: g for lk, g in zip(key.lights, gated)}
    b = Builder("material " + stage)
    calls: list[LightCall] = []
    tracked = COLOR_MATERIAL.get(key.color_material, ())
    clamp = (lambda c: b.op("clamp01", c) if isinstance(c, str) else c) if key.clamp else (lambda c: c)
    if stage == FRAGMENT:
        lit, texture_alpha = _textured(b, key, b.input(S.VERTEX_COLOR, COLOR, "surface", (0.0, 0.0, 0.0)))
        if key.separate_specular:
            lit = b.op("add", lit, b.input(S.VERTEX_SPECULAR, COLOR, "surface", (0.0, 0.0, 0.0)))
        fragment = clamp(lit) if key.texture != "NONE" or key.separate_specular else lit
        if key.fog != "NONE":
            fragment = fogged(b, key, fragment, b.input(S.POSITION, VECTOR, "surface"))
        return MaterialProgram(key, stage, _with_test(b, key, fragment, texture_alpha))

    position = b.input(S.POSITION, VECTOR, "surface")
    normal = b.input(S.NORMAL, VECTOR, "surface") if key.needs_normal else None
    view = mirror = None
    if key.needs_view:
        if key.local_viewer:
            view = b.op("normalize", b.op("sub", b.input(S.EYE, VECTOR, "surface"), position))
        else:
            view = b.op("normalize", b.input(S.VIEW_AXIS, VECTOR, "surface"))
        if key.model == "PHONG":
            mirror = b.op("reflect", b.op("scale", view, -1.0), normal)
    current = b.input(S.CURRENT_COLOR, COLOR, "surface", (1.0, 1.0, 1.0)) if tracked else None
    surface = {S.POSITION: position, S.NORMAL: normal, S.VIEW: view, S.MIRROR: mirror}
    zero = (0.0, 0.0, 0.0)

    def chain(entries, totals: list):
        for holder, lk in entries:
            program = light_program(lk, gate_of[lk.name], sides)
            feeds = {side: total if total is not None else zero for side, total in zip(SIDES, totals)}
            for item in program.inputs:
                if item.role == "surface" and item.name not in SIDES:
                    feeds[item.name] = surface[item.name]
                elif item.role == "frame":
                    feeds[item.name] = b.number(holder, item.name, item.type, "frame", item.default)
                elif item.role == "number":
                    term = next((t for t in tracked if TRACKED_INPUTS.get(t) == item.name), None)
                    if term is not None:  # the current colour times the light's colour
                        feeds[item.name] = b.op("mul", current, b.number(tracked_holder(holder, term), 1, COLOR,
                                                                         default=zero))
                    else:
                        feeds[item.name] = b.number(holder, item.name, item.type, default=item.default)
            call = b.op("call", program, tuple(sorted(feeds.items())))
            calls.append(LightCall(holder, lk, program, call))
            totals = [call] + [b.op("part", call, side) for side in SIDES[1:sides]]
        return totals

    def result(totals) -> MaterialProgram:
        outputs = [(side, clamp(total) if total is not None else zero) for side, total in zip(SIDES, totals)]
        return MaterialProgram(key, stage, b.outputs(outputs), tuple(calls))

    primary, secondary = chains(key)
    if stage == VERTEX_SPECULAR:
        return result(chain(secondary, [None] * sides))
    totals = chain(primary, [None] * sides)
    if key.base:
        if {"ambient", "emission"} & set(tracked):
            base = b.op("madd", current, b.number(BASE, 1, COLOR, default=zero), b.number(BASE, 2, COLOR, default=zero))
        else:
            base = b.number(BASE, 1, COLOR, default=zero)
        totals = [base if total is None else b.op("add", total, base) for total in totals]
    if stage == VERTEX:
        return result(totals)
    total = totals[0] if totals[0] is not None else zero
    texture_alpha = None
    if key.texture != "NONE":
        total, texture_alpha = _textured(b, key, clamp(total))
        specular = chain(secondary, [None])[0]
        if specular is not None:
            total = b.op("add", total, clamp(specular))
    total = clamp(total)
    if key.fog != "NONE":
        total = fogged(b, key, total, position)
    return MaterialProgram(key, stage, _with_test(b, key, total, texture_alpha), tuple(calls))


ALPHA = "Alpha"


def _with_test(b: Builder, key: MaterialKey, colour: Arg, texture_alpha: Arg | None = None) -> Program:
    """The program giving ``colour`` and, with an alpha test, ``Pass``
    (:func:`alpha_test`), with a blend that reads it the fragment's alpha
    (``Fragment Alpha``)."""
    if key.alpha_test == "NONE" and key.blend not in ALPHA_BLENDS:
        return b.program(colour)
    outputs = [(S.COLOR, colour)]
    if key.alpha_test != "NONE":
        outputs.append((S.PASS, alpha_test(b, key, texture_alpha)))
    if key.blend in ALPHA_BLENDS:
        factors = _alpha_factors(b, key, texture_alpha)
        outputs.append((S.FRAGMENT_ALPHA, b.op("mul", *([1.0] + factors)[-2:])))
    return b.outputs(outputs)


def _alpha_factors(b: Builder, key: MaterialKey, texture_alpha: Arg | None) -> list[Arg]:
    """The fragment alpha's factors other than 1: Af (the material's number
    or glColor's alpha; none for REPLACE) and At (where the texture
    environment reads it)."""
    af: Arg = b.input(S.CURRENT_ALPHA, FLOAT, "surface", 1.0) if reads_current_alpha(key) else \
        b.number(ALPHA, 1, FLOAT) if key.texture != "REPLACE" else 1.0
    at: Arg = texture_alpha if reads_texture_alpha(key) and texture_alpha is not None else 1.0
    return [f for f in (at, af) if f != 1.0] or [1.0]


def alpha_test(b: Builder, key: MaterialKey, texture_alpha: Arg | None = None) -> Arg:
    """1 where the fragment's alpha passes GL's alpha test (GL 2.1 section
    4.1.4), else 0.  The fragment's alpha is Af, the diffuse alpha (the
    material's number (Alpha, 1), or glColor's alpha where
    GL_COLOR_MATERIAL tracks the diffuse colour), through the texture
    environment (GL 2.1 table 3.22): MODULATE and ADD Af At, REPLACE At,
    DECAL Af.  The reference is minus the number (Alpha, 2), so the test
    reads d = alpha - reference, one multiply-add, which is 0 exactly
    where they are equal."""
    if key.alpha_test == "NEVER":
        return 0.0
    factors = _alpha_factors(b, key, texture_alpha)
    d = b.op("madd", *([1.0] + factors)[-2:], b.number(ALPHA, 2, FLOAT))
    if key.alpha_test in ("EQUAL", "NOTEQUAL"):
        equal = b.op("mul", b.op("ge", d, 0.0), b.op("ge", 0.0, d))
        return equal if key.alpha_test == "EQUAL" else b.op("sub", 1.0, equal)
    return {"LESS": lambda: b.op("gt", 0.0, d), "LEQUAL": lambda: b.op("ge", 0.0, d),
            "GREATER": lambda: b.op("gt", d, 0.0), "GEQUAL": lambda: b.op("ge", d, 0.0)}[key.alpha_test]()


#: The input each fog number is, of its holder (the number's name: the
#: node it feeds, ``numbers``): the colour the fogged colour's multiply-add adds, the
#: end that LINEAR's coordinate is taken from, the scale that multiplies
#: it, the density that multiplies the coordinate.
FOG_INPUTS = {S.FOG_COLOR: 0, S.FOG_END: 0, S.FOG_SCALE: 1, S.FOG_DENSITY: 1}


def fog_coordinate(b: Builder, key: MaterialKey, position: Arg) -> str:
    """c: the eye distance of ``position``, |z_eye| (the distance along the
    view axis from the camera) or, RADIAL, the distance from the camera."""
    offset = b.op("sub", position, b.input(S.EYE, VECTOR, "surface"))
    if key.fog_coordinate == "RADIAL":
        return b.op("length", offset)
    depth = b.op("dot", offset, b.op("normalize", b.input(S.VIEW_AXIS, VECTOR, "surface")))
    return b.op("max", depth, b.op("mul", depth, -1.0))


def fogged(b: Builder, key: MaterialKey, colour: Arg, position: Arg) -> str:
    """``colour`` through GL's fog (GL 2.1 section 3.10): f C + (1 - f) C_f
    with f = clamp((e - c) / (e - s)) (LINEAR; the scale is 1 where s = e),
    exp(-d c) (EXP) or exp(-(d c)^2) (EXP2), each in [0, 1]."""
    def number(name: str) -> str:
        return b.number(name, FOG_INPUTS[name], COLOR if name == S.FOG_COLOR else FLOAT)

    c = fog_coordinate(b, key, position)
    if key.fog == "LINEAR":
        f = b.op("clamp01", b.op("mul", b.op("sub", number(S.FOG_END), c), number(S.FOG_SCALE)))
    else:
        dc = b.op("mul", c, number(S.FOG_DENSITY))
        f = b.op("pow", math.e, b.op("mul", dc if key.fog == "EXP" else b.op("mul", dc, dc), -1.0))
    return b.op("madd", number(S.FOG_COLOR), b.op("sub", 1.0, f), b.op("scale", colour, f))


def structural_key(key: MaterialKey) -> MaterialKey:
    """``key`` without the identities of its lights (each its signature) and
    with only the kind of its colour source: what a program depends on.
    Mesa caches its vertex programs by such a key; equal structural keys
    give equal programs (``material_program``), whichever lights and
    colour attribute fill them in."""
    source = key.colour_source.partition(":")[0]
    return replace(key, lights=tuple(lk.signature for lk in key.lights), colour_source=source)


def frames(key: MaterialKey, lights: Sequence[LightParams], camera_matrix: np.ndarray | None) -> Numbers:
    """Every frame input of ``material_program(key)`` (any stage) by
    (holder, name): each light's world-space position, the unit direction to
    a directional light and a spot's axis (``light_frame``: a CAMERA-space
    light is read in the camera's frame).  What a renderer writes where the
    node trees read a light's matrix live."""
    by_name = {light.name: light for light in lights}
    values: Numbers = {}
    primary, secondary = chains(key)
    for holder, lk in primary + secondary:
        position, axis = light_frame(by_name[lk.name], camera_matrix)
        for name in _frame_inputs(lk.signature):
            values[(holder, name)] = tuple(float(v) for v in (position if name == S.LIGHT_POSITION else axis))
    return values


@lru_cache(maxsize=None)
def _frame_inputs(signature: LightKey) -> tuple[str, ...]:
    return tuple(item.name for item in light_program(signature).inputs if item.role == "frame")


def _textured(b: Builder, key: MaterialKey, colour: Arg) -> tuple[Arg, Arg | None]:
    """``colour`` through the key's texture environment (a call of
    :func:`texture_program`), or as it is without a texture; and the
    texture's clamped alpha where the alpha test reads it, else None."""
    if key.texture == "NONE":
        return colour, None
    alpha = reads_texture_alpha(key)
    program = texture_program(key.texture, alpha)
    feeds = {S.COLOR: colour}
    for item in program.inputs:
        if item.name != S.COLOR:
            feeds[item.name] = b.input(item.name, item.type, "surface", item.default)
    call = b.op("call", program, tuple(sorted(feeds.items())))
    if not alpha:
        return call, None
    return b.op("part", call, S.COLOR), b.op("part", call, S.TEXTURE_ALPHA)


# --------------------------------------------------------------------------
# The numbers


Numbers = dict[tuple[str, "str | int"], Any]


class Number(NamedTuple):
    """One number of a material program as the plan states it: an
    expression over the fields of the material, the scene and ``light``
    (the light of the number's holder, by name; "" for none)."""

    expr: Expr
    light: LightRef = ""


def number_expressions(key: MaterialKey, lambert: bool = False) -> dict[tuple[str, "str | int"], Number]:
    """Every number input of ``material_program(key)`` by (holder, name), as
    the expression it is computed by (``core.expression``): the colour
    products GL precomputes, attenuation, the spot's cos(cutoff) and
    exponent, the shininess, the base colour, the alpha's and the fog's
    numbers.  :func:`numbers` evaluates them; ``nodes.drivers`` writes them
    as drivers where a property they read is animated.  ``lambert``: the
    material's model is LAMBERT (no highlight, whatever the key)."""
    return _number_expressions(key, lambert)


def _field(owner: FieldOwner, name: str, default: float | None = None) -> Field:
    return Field(owner, name, default)


@lru_cache(maxsize=1024)
def _number_expressions(key: MaterialKey, lambert: bool) -> dict[tuple[str, "str | int"], Number]:
    exprs: dict[tuple[str, "str | int"], Number] = {}
    tracked = COLOR_MATERIAL.get(key.color_material, ())
    zero = Const((0.0, 0.0, 0.0))
    if key.base:
        if "ambient" in tracked:  # current * Base 1 + Base 2
            exprs[(BASE, 1)] = Number(_field("scene", "global_ambient"))
            exprs[(BASE, 2)] = Number(_field("material", "emission"))
        elif "emission" in tracked:
            exprs[(BASE, 1)] = Number(Const((1.0, 1.0, 1.0)))
            exprs[(BASE, 2)] = Number(_field("material", "ambient") * _field("scene", "global_ambient"))
        else:
            exprs[(BASE, 1)] = Number(BASE_COLOUR)
    if key.fog != "NONE":
        exprs[(S.FOG_COLOR, FOG_INPUTS[S.FOG_COLOR])] = Number(_field("scene", "fog_color", 0.0))
        if key.fog == "LINEAR":
            # within +-1e30, so the scale is a normal float32 (a denormal one flushes to 0 on a GPU)
            start, end = (clamp(_field("scene", name, default), -1e30, 1e30)
                          for name, default in (("fog_start", 0.0), ("fog_end", 1.0)))
            exprs[(S.FOG_END, FOG_INPUTS[S.FOG_END])] = Number(end)
            exprs[(S.FOG_SCALE, FOG_INPUTS[S.FOG_SCALE])] = Number(call("fog_scale", start, end))
        else:  # at least 0, as GL requires
            exprs[(S.FOG_DENSITY, FOG_INPUTS[S.FOG_DENSITY])] = Number(call("max", _field("scene", "fog_density", 1.0),
                                                                           0.0))
    if reads_alpha(key):  # minus the alpha test's reference, and the diffuse alpha, each in [0, 1]
        if key.alpha_test not in ("NONE", "NEVER"):
            exprs[(ALPHA, 2)] = Number(-clamp(_field("material", "alpha_reference", 0.0), 0.0, 1.0))
        if not reads_current_alpha(key) and key.texture != "REPLACE":
            exprs[(ALPHA, 1)] = Number(clamp(_field("material", "alpha", 1.0), 0.0, 1.0))
    primary, secondary = chains(key)
    for holder, lk in primary + secondary:
        for term, name, present in (("diffuse", S.DIFFUSE, lk.diffuse), ("specular", S.SPECULAR, lk.specular),
                                    ("ambient", S.AMBIENT, lk.ambient)):
            if not present:
                continue
            no_highlight = term == "specular" and lambert
            if term in tracked:  # the current colour times the light's colour, per point
                exprs[(tracked_holder(holder, term), 1)] = Number(zero if no_highlight else _field("light", term),
                                                              lk.name)
            else:
                exprs[(holder, name)] = Number(zero if no_highlight else PRODUCTS[term], lk.name)
        if lk.specular:
            exprs[(holder, S.SHININESS)] = Number(_field("material", "shininess"), lk.name)
        if lk.attenuation:
            for name, path in ((S.CONSTANT, "constant_attenuation"), (S.LINEAR, "linear_attenuation"),
                               (S.QUADRATIC, "quadratic_attenuation")):
                exprs[(holder, name)] = Number(_field("light", path), lk.name)
        if lk.spot:
            exprs[(holder, S.COS_CUTOFF)] = Number(call("cos", call("min", _field("light", "spot_cutoff"),
                                                                  math.pi / 2.0)), lk.name)
            exprs[(holder, S.EXPONENT)] = Number(_field("light", "spot_exponent"), lk.name)
    return exprs


def numbers(key: MaterialKey, material: MaterialParams, lights: Sequence[LightParams],
            scene: SceneParams) -> Numbers:
    """Every number input of ``material_program(key)`` by (holder, name)
    (its input is ``number_input(holder, name)``), as a float or an RGB
    tuple: :func:`number_expressions` evaluated for these parameters."""
    by_name = {light.name: light for light in lights}
    return {where: function(material, by_name.get(light), scene)
            for where, light, function in _number_functions(key, material.model == "LAMBERT")}


@lru_cache(maxsize=1024)
def _number_functions(key: MaterialKey, lambert: bool) -> tuple[tuple[tuple, LightRef, Callable], ...]:
    """The key's numbers, each with its light and its compiled expression."""
    return tuple((where, number.light, expression.fields_function(number.expr))
                 for where, number in number_expressions(key, lambert).items())


# --------------------------------------------------------------------------
# The reference primitive table: NumPy, float64


def _np_normalize(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0.0, v / np.where(n > 0.0, n, 1.0), 0.0)


def _np_dot(a, b):
    return np.sum(np.asarray(a) * np.asarray(b), axis=-1)


def _np_scalar(x):
    """A float broadcast against vectors as a column."""
    x = np.asarray(x, float)
    return x[..., None] if x.ndim else x


def _np_pow(a, b):
    with np.errstate(over="ignore", under="ignore", divide="ignore", invalid="ignore"):
        return np.power(np.asarray(a, float), np.asarray(b, float))


def _np_clamp(a):
    a = np.asarray(a, float)
    return np.where(np.isnan(a), 1.0, np.clip(a, 0.0, 1.0))


def _np_madd(a, b, c, types):
    if types[1] == FLOAT and types[0] != FLOAT:
        b = _np_scalar(b)
    return np.asarray(a) * b + np.asarray(c)


NUMPY: dict[str, Callable] = {
    "add": lambda a, b: np.asarray(a) + np.asarray(b),
    "sub": lambda a, b: np.asarray(a) - np.asarray(b),
    "mul": lambda a, b: np.asarray(a) * np.asarray(b),
    "scale": lambda a, b: np.asarray(a) * _np_scalar(b),
    "div": lambda a, b: np.asarray(a) / np.asarray(b),
    "max": lambda a, b: np.maximum(a, b),
    "min": lambda a, b: np.minimum(a, b),
    "dot": _np_dot,
    "length": lambda a: np.linalg.norm(a, axis=-1),
    "normalize": _np_normalize,
    "reflect": lambda i, n: np.asarray(i) - 2.0 * _np_scalar(_np_dot(n, i)) * np.asarray(n),
    "pow": _np_pow,
    "gt": lambda a, b: (np.asarray(a) > np.asarray(b)).astype(float),
    "ge": lambda a, b: (np.asarray(a) >= np.asarray(b)).astype(float),
    "clamp01": _np_clamp,
}


def evaluate(program: Program, inputs: Mapping[str, Any]) -> np.ndarray:
    """Run ``program`` on arrays (N points: floats (N,), vectors (N, 3)) in
    float64, missing inputs taking their defaults; its result."""
    return next(iter(evaluate_outputs(program, inputs).values()))


def evaluate_outputs(program: Program, inputs: Mapping[str, Any]) -> dict[str, np.ndarray]:
    """Every output of ``program`` (see :func:`evaluate`), by name."""
    values: dict[str, Any] = {}
    types: dict[str, ValueType] = {}
    for item in program.inputs:
        value = inputs.get(item.name, item.default)
        if value is None:
            raise KeyError(f"{program.name}: no value for input {item.name!r}")
        values[item.name] = np.asarray(value, float)
        types[item.name] = item.type

    def arg(a):
        if not isinstance(a, str):
            return np.asarray(a, float)
        value = values[a]
        return next(iter(value.values())) if isinstance(value, dict) else value

    for op in program.ops:
        result: Any  # a call's outputs by name, or one value
        if op.prim == "call":
            sub, feeds = op.args
            result = evaluate_outputs(sub, {k: arg(v) for k, v in feeds})
        elif op.prim == "part":
            result = values[op.args[0]][op.args[1]]
        else:
            arg_types = [types[a] if isinstance(a, str) else (VECTOR if isinstance(a, tuple) else FLOAT)
                         for a in op.args]
            if op.prim == "select":
                cond, value = arg(op.args[0]), arg(op.args[1])
                if arg_types[1] != FLOAT:
                    cond = _np_scalar(cond)
                result = np.where(cond > 0.5, value, 0.0)
            elif op.prim == "madd":
                result = _np_madd(arg(op.args[0]), arg(op.args[1]), arg(op.args[2]), arg_types)
            else:
                result = NUMPY[op.prim](*(arg(a) for a in op.args))
        values[op.out] = result
        types[op.out] = op.type
    return {name: arg(value) for name, value, _type in program.outputs}

"""The plan's primitives as shading-language source (OSL, GLSL).

A program (``core.plan``) becomes straight-line declarations, one per
instruction, with sub-program calls inlined under a prefix of their own;
each language is a table of types, constants and templates.  The source
computes exactly the plan's instructions, so the edge rules stated there
hold: the templates keep zero vectors zero, 0^0 = 1, and a value a
``select`` leaves out (a NaN power of a negative cosine) never reaches the
result.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping

from .plan import COLOR, FLOAT, VECTOR, Op, Program, ValueType


@dataclass(frozen=True)
class Language:
    """``types``: the type names; ``vector``: a 3-tuple constant's
    constructor by type; ``templates``: each primitive's expression by its
    arguments (``{0}``, ``{1}``...) and, where it depends on the result
    type, ``{zero}`` (that type's zero) or ``{t}`` (its name)."""

    name: str
    types: Mapping[ValueType, str]
    templates: Mapping[str, str]
    typed: Mapping[tuple[str, ValueType], str]  # (primitive, result type): a template for that type only

    def constant(self, value, type_: ValueType) -> str:
        if isinstance(value, tuple):
            return f"{self.types[type_ if type_ != FLOAT else VECTOR]}({', '.join(_number(v) for v in value[:3])})"
        number = _number(value)
        return number if type_ == FLOAT else f"{self.types[type_]}({number})"

    def zero(self, type_: ValueType) -> str:
        return "0.0" if type_ == FLOAT else f"{self.types[type_]}(0.0)"

    def template(self, op: Op) -> str:
        return self.typed.get((op.prim, op.type), self.templates[op.prim])


def _number(value) -> str:
    text = repr(float(value))
    return text if "e" in text or "." in text or "inf" in text or "nan" in text else text + ".0"


#: The primitives both languages write alike.
_COMMON_TEMPLATES = {
    "add": "{0} + {1}", "sub": "{0} - {1}", "mul": "{0} * {1}", "scale": "{0} * {1}",
    "madd": "{0} * {1} + {2}", "div": "{0} / {1}", "max": "max({0}, {1})", "min": "min({0}, {1})",
    "dot": "dot({0}, {1})", "length": "length({0})", "normalize": "ff_normalize({0})",
    "reflect": "reflect({0}, {1})",
    "gt": "({0} > {1}) ? 1.0 : 0.0", "ge": "({0} >= {1}) ? 1.0 : 0.0",
    "select": "({0} != 0.0) ? {1} : {zero}",
}

OSL = Language(
    name="osl",
    types={FLOAT: "float", VECTOR: "vector", COLOR: "color"},
    templates={**_COMMON_TEMPLATES, "pow": "pow({0}, {1})", "clamp01": "clamp({0}, {t}(0.0), {t}(1.0))"},
    typed={("clamp01", FLOAT): "clamp({0}, 0.0, 1.0)"},
)
OSL_PRELUDE = "vector ff_normalize(vector a) { float l = length(a); return l > 0 ? a / l : vector(0); }"

GLSL = Language(
    name="glsl",
    types={FLOAT: "float", VECTOR: "vec3", COLOR: "vec3"},
    templates={**_COMMON_TEMPLATES, "pow": "ff_pow({0}, {1})", "clamp01": "ff_clamp01({0})"},
    typed={},
)
#: GLSL's normalize and pow are undefined at a zero vector and at 0^0, its
#: clamp at NaN: these give the plan's values there (NaN clamps to 1).
GLSL_PRELUDE = "\n".join([
    "vec3 ff_normalize(vec3 a) { float l = length(a); return l > 0.0 ? a / l : vec3(0.0); }",
    "float ff_pow(float a, float b) { return b == 0.0 ? 1.0 : (a > 0.0 ? pow(a, b) : 0.0); }",
    "float ff_clamp01(float a) { return isnan(a) ? 1.0 : clamp(a, 0.0, 1.0); }",
    "vec3 ff_clamp01(vec3 a) { return mix(clamp(a, 0.0, 1.0), vec3(1.0), isnan(a)); }",
])


def emit(language: Language, program: Program, feeds: Mapping[str, str], prefix: str = "t_",
         indent: str = "    ") -> tuple[list[str], dict[str, str]]:
    """Declarations computing ``program`` with its inputs given by
    ``feeds`` (input name -> an expression; a missing one is its default),
    and the expression of each output."""
    values: dict[str, str] = {}
    types: dict[str, ValueType] = {}
    for item in program.inputs:
        types[item.name] = item.type
        if item.name in feeds:
            values[item.name] = feeds[item.name]
        elif item.default is not None:
            values[item.name] = language.constant(item.default, item.type)
        else:
            raise KeyError(f"{program.name}: no value for input {item.name!r}")
    lines: list[str] = []

    def arg(a, type_: ValueType) -> str:
        if isinstance(a, str):
            return values[a]
        return language.constant(a, type_)

    calls: dict[str, dict[str, str]] = {}  # a call's outputs, for its parts
    for op in program.ops:
        name = prefix + op.out
        if op.prim == "call":
            sub, sub_feeds = op.args
            sub_types = {i.name: i.type for i in sub.inputs}
            resolved = {k: arg(v, sub_types[k]) for k, v in sub_feeds}
            sub_lines, outputs = emit(language, sub, resolved, name + "_", indent)
            lines += sub_lines
            calls[op.out] = outputs
            expression = outputs[sub.outputs[0][0]]
        elif op.prim == "part":
            expression = calls[op.args[0]][op.args[1]]
        else:
            arg_types = _argument_types(op, types)
            args = [arg(a, t) for a, t in zip(op.args, arg_types)]
            expression = language.template(op).format(*args, zero=language.zero(op.type), t=language.types[op.type])
        lines.append(f"{indent}{language.types[op.type]} {name} = {expression};")
        values[op.out] = name
        types[op.out] = op.type
    outputs = {}
    for output, value, type_ in program.outputs:
        outputs[output] = arg(value, type_)
    return lines, outputs


def _argument_types(op: Op, types: Mapping[str, ValueType]) -> list[ValueType]:
    """The type each argument of ``op`` is read as (a constant takes it
    from the instruction: a float where the primitive reads one)."""
    floats = {"scale": (1,), "select": (0,), "pow": (0, 1), "div": (0, 1), "gt": (0, 1), "ge": (0, 1)}
    result: list[ValueType] = []
    for index, a in enumerate(op.args):
        if isinstance(a, str):
            result.append(types[a])
        elif index in floats.get(op.prim, ()) or not isinstance(a, tuple):
            result.append(FLOAT if not isinstance(a, tuple) else op.type)
        else:
            result.append(op.type if op.type != FLOAT else VECTOR)
    return result

"""The plan's primitives as Blender nodes (``core.plan``).

One table serves both node backends: Cycles' and EEVEE's shader trees and
the per-vertex Geometry Nodes groups, whose Math and Vector Math nodes are
the same.  Each primitive becomes the fewest nodes that compute it: ``ge``
is 1 - (a < b), ``select`` multiplies by the 0/1 condition (its value is
finite wherever the plan selects it, and Blender's power is safe
elsewhere).
"""

from __future__ import annotations

from typing import AbstractSet, Any, Callable, Mapping

from ..core.plan import COLOR, FLOAT, VECTOR, Op, Program, ValueType
from .graph import Graph

SOCKET_TYPES = {FLOAT: "NodeSocketFloat", VECTOR: "NodeSocketVector", COLOR: "NodeSocketColor"}


def socket_default(type_: ValueType, value: Any) -> Any:
    """An input's default as its socket holds it (a colour socket has alpha)."""
    if value is None:
        return None
    if type_ == COLOR:
        return tuple(value)[:3] + (1.0,)
    return value


def interface(program: Program, skip: AbstractSet[str] = frozenset()) -> list[tuple[str, str, Any]]:
    """A group interface for ``program``'s inputs: (name, socket type, default)."""
    return [(i.name, SOCKET_TYPES[i.type], socket_default(i.type, i.default)) for i in program.inputs
            if i.name not in skip]


def _vector(op: Op) -> bool:
    return op.type != FLOAT


def _arith(vector_op: str, float_op: str) -> Callable:
    return lambda g, op, a: (g.vmath(vector_op, *a) if _vector(op) else g.math(float_op, *a))


def _madd(g: Graph, op: Op, a) -> Any:
    if _vector(op):
        return g.vmath("MULTIPLY_ADD", a[0], a[1], c=a[2])
    return g.math("MULTIPLY_ADD", a[0], a[1], a[2])


def _select(g: Graph, op: Op, a) -> Any:
    if _vector(op):
        return g.vmath("SCALE", a[1], scale=a[0])
    return g.math("MULTIPLY", a[0], a[1])


def _clamp(g: Graph, op: Op, a) -> Any:
    return g.clamp01(a[0]) if _vector(op) else g.clamp01_float(a[0])


PRIMITIVES: dict[str, Callable] = {
    "add": _arith("ADD", "ADD"),
    "sub": _arith("SUBTRACT", "SUBTRACT"),
    "mul": _arith("MULTIPLY", "MULTIPLY"),
    "scale": lambda g, op, a: g.vmath("SCALE", a[0], scale=a[1]),
    "madd": _madd,
    "div": lambda g, op, a: g.math("DIVIDE", a[0], a[1]),
    "max": _arith("MAXIMUM", "MAXIMUM"),
    "min": _arith("MINIMUM", "MINIMUM"),
    "dot": lambda g, op, a: g.vmath("DOT_PRODUCT", a[0], a[1]),
    "length": lambda g, op, a: g.vmath("LENGTH", a[0]),
    "normalize": lambda g, op, a: g.vmath("NORMALIZE", a[0]),
    "reflect": lambda g, op, a: g.vmath("REFLECT", a[0], a[1]),
    "pow": lambda g, op, a: g.math("POWER", a[0], a[1]),
    "gt": lambda g, op, a: g.math("GREATER_THAN", a[0], a[1]),
    "ge": lambda g, op, a: g.math("SUBTRACT", 1.0, g.math("LESS_THAN", a[0], a[1])),
    "select": _select,
    "clamp01": _clamp,
}

#: Emits a call instruction: (graph, instruction, resolved feeds) -> the
#: sub-program's outputs by name.
Call = Callable[[Graph, Op, dict[str, Any]], dict[str, Any]]


def emit(g: Graph, program: Program, feeds: Mapping[str, Any], call: Call | None = None) -> Any:
    """Emit ``program`` into ``g`` with its inputs fed by ``feeds`` (input
    name -> a socket or a constant; a missing one is its default); the
    socket (or constant) of its result.  ``call(g, op, feeds)`` emits a
    sub-program (a group node, or the sub-program inline by default)."""
    return emit_outputs(g, program, feeds, call)[program.outputs[0][0]]


def emit_outputs(g: Graph, program: Program, feeds: Mapping[str, Any], call: Call | None = None) -> dict[str, Any]:
    """Like :func:`emit`: every output of ``program``, by name."""
    values: dict[str, Any] = {i.name: feeds.get(i.name, socket_default(i.type, i.default)) for i in program.inputs}

    def value(arg):
        if not isinstance(arg, str):
            return arg
        found = values[arg]
        return next(iter(found.values())) if isinstance(found, dict) else found

    for op in program.ops:
        if op.prim == "call":
            sub, sub_feeds = op.args
            resolved = {name: value(arg) for name, arg in sub_feeds}
            values[op.out] = call(g, op, resolved) if call is not None else emit_outputs(g, sub, resolved)
        elif op.prim == "part":
            values[op.out] = values[op.args[0]][op.args[1]]
        else:
            values[op.out] = PRIMITIVES[op.prim](g, op, [value(a) for a in op.args])
    return {name: value(arg) for name, arg, _type in program.outputs}



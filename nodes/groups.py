"""The reusable fixed-function node groups.

Each group is built once per file, tagged (``tags``) with its builder and
a version, and reused by every material; a group from an older version is
replaced by a new one everywhere it is used.  A group of the artist's that
happens to have the same name is neither used nor touched.  Artists find
them in the Shader Editor's Add menu under "Fixed Function".
"""

from __future__ import annotations

from typing import Callable

import bpy

from ..core.lighting import ATTENUATION_FLOOR
from .graph import new_group
from .sockets import S
from .tags import Groups

VERSION = 3

V, F, C = "NodeSocketVector", "NodeSocketFloat", "NodeSocketColor"
WHITE = (1.0, 1.0, 1.0, 1.0)


def _light_vector():
    tree, g, gi, go = new_group("FF Light Vector", [(S.POSITION, V, None), (S.LIGHT_POSITION, V, None)],
                                [(S.DIRECTION, V), (S.DISTANCE, F)])
    to_light = g.vmath("SUBTRACT", gi.outputs[S.LIGHT_POSITION], gi.outputs[S.POSITION])
    g.feed(go.inputs[S.DIRECTION], g.vmath("NORMALIZE", to_light))
    g.feed(go.inputs[S.DISTANCE], g.vmath("LENGTH", to_light))
    return tree


def _attenuation():
    tree, g, gi, go = new_group("FF Attenuation",
                                [(S.DISTANCE, F, 0.0), (S.CONSTANT, F, 1.0), (S.LINEAR, F, 0.0), (S.QUADRATIC, F, 0.0)],
                                [(S.FACTOR, F)])
    d = gi.outputs[S.DISTANCE]
    # kc + d (kl + d kq), floored so that an all-zero set stays finite.
    inner = g.math("MULTIPLY_ADD", gi.outputs[S.QUADRATIC], d, gi.outputs[S.LINEAR])
    den = g.math("MULTIPLY_ADD", inner, d, gi.outputs[S.CONSTANT])
    g.feed(go.inputs[S.FACTOR], g.math("DIVIDE", 1.0, g.math("MAXIMUM", den, ATTENUATION_FLOOR)))
    return tree


def _spotlight():
    tree, g, gi, go = new_group("FF Spotlight",
                                [(S.DIRECTION, V, None), (S.SPOT_DIRECTION, V, None),
                                 (S.COS_CUTOFF, F, 0.0), (S.EXPONENT, F, 0.0)],
                                [(S.FACTOR, F)])
    # cos of the angle between the spot axis and the ray from the light: -l . d
    cos_angle = g.math("MULTIPLY", g.vmath("DOT_PRODUCT", gi.outputs[S.DIRECTION], gi.outputs[S.SPOT_DIRECTION]), -1.0)
    inside = g.math("SUBTRACT", 1.0, g.math("LESS_THAN", cos_angle, gi.outputs[S.COS_CUTOFF]))
    falloff = g.math("POWER", g.math("MAXIMUM", cos_angle, 0.0), gi.outputs[S.EXPONENT])
    g.feed(go.inputs[S.FACTOR], g.math("MULTIPLY", inside, falloff))
    return tree


def _lambert():
    tree, g, gi, go = new_group("FF Lambert", [(S.NORMAL, V, None), (S.DIRECTION, V, None), (S.COLOR, C, WHITE)],
                                [(S.COLOR, C)])
    ndl = g.math("MAXIMUM", g.vmath("DOT_PRODUCT", gi.outputs[S.NORMAL], gi.outputs[S.DIRECTION]), 0.0)
    g.feed(go.inputs[S.COLOR], g.vmath("SCALE", gi.outputs[S.COLOR], scale=ndl))
    return tree


def _specular(name: str, cosine: Callable) -> Callable:
    """Builder of a specular group; ``cosine(g, n, l, v, ndl)`` gives the
    cosine raised to the shininess.  The term is zero where n.l <= 0."""

    def build():
        tree, g, gi, go = new_group(name, [(S.NORMAL, V, None), (S.DIRECTION, V, None), (S.VIEW, V, None),
                                           (S.SHININESS, F, 0.0), (S.COLOR, C, WHITE)],
                                    [(S.COLOR, C)])
        n, l, v = gi.outputs[S.NORMAL], gi.outputs[S.DIRECTION], gi.outputs[S.VIEW]
        ndl = g.vmath("DOT_PRODUCT", n, l)
        facing = g.math("GREATER_THAN", ndl, 0.0)
        power = g.math("POWER", g.math("MAXIMUM", cosine(g, n, l, v, ndl), 0.0), gi.outputs[S.SHININESS])
        g.feed(go.inputs[S.COLOR], g.vmath("SCALE", gi.outputs[S.COLOR], scale=g.math("MULTIPLY", facing, power)))
        return tree

    return build


def _blinn_cosine(g, n, l, v, ndl):
    return g.vmath("DOT_PRODUCT", n, g.vmath("NORMALIZE", g.vmath("ADD", l, v)))


def _phong_cosine(g, n, l, v, ndl):
    reflected = g.vmath("SUBTRACT", g.vmath("SCALE", n, scale=g.math("MULTIPLY", ndl, 2.0)), l)
    return g.vmath("DOT_PRODUCT", reflected, v)


BUILDERS: dict[str, Callable] = {
    "FF Light Vector": _light_vector,
    "FF Attenuation": _attenuation,
    "FF Spotlight": _spotlight,
    "FF Lambert": _lambert,
    "FF Phong": _specular("FF Phong", _phong_cosine),
    "FF Blinn-Phong": _specular("FF Blinn-Phong", _blinn_cosine),
}


def ensure_group(name: str, groups: Groups | None = None) -> bpy.types.NodeTree:
    """The named group at the current version, found by its tag (built, or
    built anew beside an older version, when needed)."""
    groups = groups or Groups()
    return groups.build("group:" + name, VERSION, BUILDERS[name])

"""The reusable fixed-function node groups.

Each group is built once per file, tagged with a version, and reused by
every material; a group from an older version is rebuilt in place, so the
materials that use it keep working.  Artists find them in the Shader
Editor's Add menu under "Fixed Function".
"""

from __future__ import annotations

from typing import Callable

import bpy

from ..core.lighting import ATTENUATION_FLOOR
from .graph import new_group

VERSION = 1
VERSION_PROP = "ff_version"

V, F, C = "NodeSocketVector", "NodeSocketFloat", "NodeSocketColor"
WHITE = (1.0, 1.0, 1.0, 1.0)


def _light_vector(tree):
    tree, g, gi, go = new_group("FF Light Vector", [("Position", V, None), ("Light Position", V, None)],
                                [("Direction", V), ("Distance", F)], tree)
    to_light = g.vmath("SUBTRACT", gi.outputs["Light Position"], gi.outputs["Position"])
    g.feed(go.inputs["Direction"], g.vmath("NORMALIZE", to_light))
    g.feed(go.inputs["Distance"], g.vmath("LENGTH", to_light))
    return tree


def _attenuation(tree):
    tree, g, gi, go = new_group("FF Attenuation",
                                [("Distance", F, 0.0), ("Constant", F, 1.0), ("Linear", F, 0.0), ("Quadratic", F, 0.0)],
                                [("Factor", F)], tree)
    d = gi.outputs["Distance"]
    # kc + d (kl + d kq), floored so that an all-zero set stays finite.
    inner = g.math("MULTIPLY_ADD", gi.outputs["Quadratic"], d, gi.outputs["Linear"])
    den = g.math("MULTIPLY_ADD", inner, d, gi.outputs["Constant"])
    g.feed(go.inputs["Factor"], g.math("DIVIDE", 1.0, g.math("MAXIMUM", den, ATTENUATION_FLOOR)))
    return tree


def _spotlight(tree):
    tree, g, gi, go = new_group("FF Spotlight",
                                [("Direction", V, None), ("Spot Direction", V, None),
                                 ("Cos Cutoff", F, 0.0), ("Exponent", F, 0.0)],
                                [("Factor", F)], tree)
    # cos of the angle between the spot axis and the ray from the light: -l . d
    cos_angle = g.math("MULTIPLY", g.vmath("DOT_PRODUCT", gi.outputs["Direction"], gi.outputs["Spot Direction"]), -1.0)
    inside = g.math("SUBTRACT", 1.0, g.math("LESS_THAN", cos_angle, gi.outputs["Cos Cutoff"]))
    falloff = g.math("POWER", g.math("MAXIMUM", cos_angle, 0.0), gi.outputs["Exponent"])
    g.feed(go.inputs["Factor"], g.math("MULTIPLY", inside, falloff))
    return tree


def _lambert(tree):
    tree, g, gi, go = new_group("FF Lambert", [("Normal", V, None), ("Direction", V, None), ("Color", C, WHITE)],
                                [("Color", C)], tree)
    ndl = g.math("MAXIMUM", g.vmath("DOT_PRODUCT", gi.outputs["Normal"], gi.outputs["Direction"]), 0.0)
    g.feed(go.inputs["Color"], g.vmath("SCALE", gi.outputs["Color"], scale=ndl))
    return tree


def _specular(name: str, cosine: Callable) -> Callable:
    """Builder of a specular group; ``cosine(g, n, l, v, ndl)`` gives the
    cosine raised to the shininess.  The term is zero where n.l <= 0."""

    def build(tree):
        tree, g, gi, go = new_group(name, [("Normal", V, None), ("Direction", V, None), ("View", V, None),
                                           ("Shininess", F, 0.0), ("Color", C, WHITE)],
                                    [("Color", C)], tree)
        n, l, v = gi.outputs["Normal"], gi.outputs["Direction"], gi.outputs["View"]
        ndl = g.vmath("DOT_PRODUCT", n, l)
        facing = g.math("GREATER_THAN", ndl, 0.0)
        power = g.math("POWER", g.math("MAXIMUM", cosine(g, n, l, v, ndl), 0.0), gi.outputs["Shininess"])
        g.feed(go.inputs["Color"], g.vmath("SCALE", gi.outputs["Color"], scale=g.math("MULTIPLY", facing, power)))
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


def ensure_group(name: str) -> bpy.types.NodeTree:
    """The named group at the current version, built or rebuilt in place."""
    tree = bpy.data.node_groups.get(name)
    if tree is not None and tree.get(VERSION_PROP) == VERSION and tree.bl_idname == "ShaderNodeTree":
        return tree
    if tree is not None and tree.bl_idname != "ShaderNodeTree":
        tree = None
    tree = BUILDERS[name](tree)
    tree.name = name
    tree[VERSION_PROP] = VERSION
    return tree

"""One lighting group per light *signature*, generated once and shared.

Mesa's fixed-function vertex program generates code per state key and
caches it; here the signature of a lit term (``LightKey.signature``: light
kind, which terms, model) selects a node group written out in plain Vector
Math and Math nodes, as few per pixel as they allow.  A material then holds one group node per light, chained: each adds
its light's contribution to the colour it receives.  Small material trees
keep sync fast, since Blender's per-node cost grows with the size of the
tree.
"""

from __future__ import annotations

import bpy

from ..core.lighting import ATTENUATION_FLOOR, LightKey
from .graph import new_group
from .groups import VERSION
from .sockets import S
from .tags import Groups

V, F, C = "NodeSocketVector", "NodeSocketFloat", "NodeSocketColor"
BLACK = (0.0, 0.0, 0.0, 1.0)


def signature_inputs(key: LightKey) -> list[tuple[str, str, object]]:
    """The interface of a signature's group: surface, light frame, numbers."""
    sockets = [(S.COLOR, C, BLACK)]
    sockets.append((S.POSITION, V, None) if key.positional else (S.TO_LIGHT, V, None))
    if key.spot:
        sockets += [(S.AXIS, V, None), (S.COS_CUTOFF, F, 0.0), (S.EXPONENT, F, 0.0)]
    if key.attenuation:
        sockets += [(S.CONSTANT, F, 1.0), (S.LINEAR, F, 0.0), (S.QUADRATIC, F, 0.0)]
    if key.positional:
        sockets.append((S.LIGHT_POSITION, V, None))
    if key.diffuse or key.specular:
        sockets.append((S.NORMAL, V, None))
    if key.specular:
        sockets += [(S.MIRROR if key.model == "PHONG" else S.VIEW, V, None), (S.SHININESS, F, 0.0),
                    (S.SPECULAR, C, BLACK)]
    if key.diffuse:
        sockets.append((S.DIFFUSE, C, BLACK))
    if key.ambient:
        sockets.append((S.AMBIENT, C, BLACK))
    return sockets


def ensure_light_group(key: LightKey, groups: Groups) -> bpy.types.NodeTree:
    """The shared group of ``key``'s signature."""
    signature = key.signature
    return groups.build("signature:" + signature.code, VERSION, lambda: _build(signature))


def _build(key: LightKey) -> bpy.types.NodeTree:
    """The light's contribution in as few per-pixel nodes as Vector Math and
    Math allow (Cycles' SVM interprets each node for every pixel): n.l once
    for both terms, ``ambient + diffuse max(n.l, 0)`` and ``+ specular s``
    as MULTIPLY_ADDs, the factor applied while adding to the colour."""
    tree, g, gi, go = new_group("FF Light " + key.code, signature_inputs(key), [(S.COLOR, C)])
    i = gi.outputs
    if key.positional:
        to_light = g.vmath("SUBTRACT", i[S.LIGHT_POSITION], i[S.POSITION])
        direction, distance = g.vmath("NORMALIZE", to_light), g.vmath("LENGTH", to_light)
    else:
        direction, distance = i[S.TO_LIGHT], None
    terms = i[S.AMBIENT] if key.ambient else None
    ndl = g.vmath("DOT_PRODUCT", i[S.NORMAL], direction) if key.diffuse or key.specular else None
    if key.diffuse:
        lit = g.math("MAXIMUM", ndl, 0.0)
        terms = g.vmath("MULTIPLY_ADD", i[S.DIFFUSE], lit, c=terms) if terms is not None else \
            g.vmath("SCALE", i[S.DIFFUSE], scale=lit)
    if key.specular:
        if key.model == "PHONG":  # r . v = reflect(-v, n) . l, the mirrored view shared by the material
            cosine = g.vmath("DOT_PRODUCT", i[S.MIRROR], direction)
        else:
            cosine = g.vmath("DOT_PRODUCT", i[S.NORMAL], g.vmath("NORMALIZE", g.vmath("ADD", direction, i[S.VIEW])))
        power = g.math("POWER", g.math("MAXIMUM", cosine, 0.0), i[S.SHININESS])
        strength = g.math("MULTIPLY", g.math("GREATER_THAN", ndl, 0.0), power)  # none where n.l <= 0
        terms = g.vmath("MULTIPLY_ADD", i[S.SPECULAR], strength, c=terms) if terms is not None else \
            g.vmath("SCALE", i[S.SPECULAR], scale=strength)
    factor = None
    if key.attenuation:
        d = distance
        den = g.math("MULTIPLY_ADD", g.math("MULTIPLY_ADD", i[S.QUADRATIC], d, i[S.LINEAR]), d, i[S.CONSTANT])
        factor = g.math("DIVIDE", 1.0, g.math("MAXIMUM", den, ATTENUATION_FLOOR))
    if key.spot:
        # cos of the angle between the spot direction (-axis) and the ray from
        # the light (-l): l . axis.  Inside the cone it exceeds cos(cutoff) >= 0,
        # so the power needs no clamp (outside, Cycles' power is finite and x 0).
        cosine = g.vmath("DOT_PRODUCT", direction, i[S.AXIS])
        spot = g.math("MULTIPLY", g.math("GREATER_THAN", cosine, i[S.COS_CUTOFF]),
                      g.math("POWER", cosine, i[S.EXPONENT]))
        factor = spot if factor is None else g.math("MULTIPLY", factor, spot)
    if factor is not None:
        total = g.vmath("MULTIPLY_ADD", terms, factor, c=i[S.COLOR])
    else:
        total = g.vmath("ADD", i[S.COLOR], terms)
    g.feed(go.inputs[S.COLOR], total)
    return tree

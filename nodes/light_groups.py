"""One lighting group per light *signature*, generated once and shared.

Mesa's fixed-function vertex program generates code per state key and
caches it; here the signature of a lit term (``LightKey.signature``: light
kind, which terms, model) selects a node group built from the reusable FF
groups.  A material then holds one group node per light, chained: each adds
its light's contribution to the colour it receives.  Small material trees
keep sync fast, since Blender's per-node cost grows with the size of the
tree.
"""

from __future__ import annotations

import bpy

from ..core.lighting import LightKey
from .graph import new_group
from .groups import VERSION, ensure_group
from .sockets import S
from .tags import Groups

V, F, C = "NodeSocketVector", "NodeSocketFloat", "NodeSocketColor"
BLACK = (0.0, 0.0, 0.0, 1.0)
SPECULAR_GROUPS = {"PHONG": "FF Phong", "BLINN_PHONG": "FF Blinn-Phong"}


def signature_inputs(key: LightKey) -> list[tuple[str, str, object]]:
    """The interface of a signature's group: surface, light frame, numbers."""
    sockets = [(S.COLOR, C, BLACK)]
    sockets.append((S.POSITION, V, None) if key.positional else (S.TO_LIGHT, V, None))
    if key.spot:
        sockets += [(S.SPOT_DIRECTION, V, None), (S.COS_CUTOFF, F, 0.0), (S.EXPONENT, F, 0.0)]
    if key.attenuation:
        sockets += [(S.CONSTANT, F, 1.0), (S.LINEAR, F, 0.0), (S.QUADRATIC, F, 0.0)]
    if key.positional:
        sockets.append((S.LIGHT_POSITION, V, None))
    if key.diffuse or key.specular:
        sockets.append((S.NORMAL, V, None))
    if key.specular:
        sockets += [(S.VIEW, V, None), (S.SHININESS, F, 0.0), (S.SPECULAR, C, BLACK)]
    if key.diffuse:
        sockets.append((S.DIFFUSE, C, BLACK))
    if key.ambient:
        sockets.append((S.AMBIENT, C, BLACK))
    return sockets


def ensure_light_group(key: LightKey, groups: Groups) -> bpy.types.NodeTree:
    """The shared group of ``key``'s signature."""
    signature = key.signature
    return groups.build("signature:" + signature.code, VERSION, lambda: _build(signature, groups))


def _build(key: LightKey, groups: Groups) -> bpy.types.NodeTree:
    tree, g, gi, go = new_group("FF Light " + key.code, signature_inputs(key), [(S.COLOR, C)])
    i = gi.outputs
    if key.positional:
        vec = g.group(ensure_group("FF Light Vector", groups), "Vector",
                      **{S.POSITION: i[S.POSITION], S.LIGHT_POSITION: i[S.LIGHT_POSITION]})
        direction, distance = vec.outputs[S.DIRECTION], vec.outputs[S.DISTANCE]
    else:
        direction, distance = i[S.TO_LIGHT], None
    terms = None
    if key.diffuse:
        terms = g.group(ensure_group("FF Lambert", groups), "Lambert", **{
            S.NORMAL: i[S.NORMAL], S.DIRECTION: direction, S.COLOR: i[S.DIFFUSE]}).outputs[S.COLOR]
    if key.specular:
        spec = g.group(ensure_group(SPECULAR_GROUPS[key.model], groups), "Specular", **{
            S.NORMAL: i[S.NORMAL], S.DIRECTION: direction, S.VIEW: i[S.VIEW], S.SHININESS: i[S.SHININESS],
            S.COLOR: i[S.SPECULAR]}).outputs[S.COLOR]
        terms = spec if terms is None else g.vmath("ADD", terms, spec)
    if key.ambient:
        terms = i[S.AMBIENT] if terms is None else g.vmath("ADD", terms, i[S.AMBIENT])
    factor = None
    if key.attenuation:
        factor = g.group(ensure_group("FF Attenuation", groups), "Attenuation", **{
            S.DISTANCE: distance, S.CONSTANT: i[S.CONSTANT], S.LINEAR: i[S.LINEAR],
            S.QUADRATIC: i[S.QUADRATIC]}).outputs[S.FACTOR]
    if key.spot:
        spot = g.group(ensure_group("FF Spotlight", groups), "Spot", **{
            S.DIRECTION: direction, S.SPOT_DIRECTION: i[S.SPOT_DIRECTION], S.COS_CUTOFF: i[S.COS_CUTOFF],
            S.EXPONENT: i[S.EXPONENT]}).outputs[S.FACTOR]
        factor = spot if factor is None else g.math("MULTIPLY", factor, spot)
    if factor is not None:
        terms = g.vmath("SCALE", terms, scale=factor)
    g.feed(go.inputs[S.COLOR], g.vmath("ADD", i[S.COLOR], terms))
    return tree

"""The GL texture environment as one small group per mode.

GL 2.1 table 3.22 combines the lit (primary) colour Cf with the texture's
colour Ct and alpha At: MODULATE Cf Ct, REPLACE Ct, DECAL Cf (1 - At) + Ct At,
ADD Cf + Ct.  An RGB texture is one whose alpha is 1 (the unlinked default).
The texture inputs are clamped to [0, 1], the range a GL texture holds.

The texture itself is whatever the artist links into the generated
"Texture" node's inputs; the links are remembered on the artist's node by a
tag (``FEEDS``), so a rebuild, or turning the lighting off and on again,
links it once more.
"""

from __future__ import annotations

import bpy

from .graph import new_group
from .sockets import S
from .tags import GENERATED, SLOT, TAG, Groups

VERSION = 1
C, F = "NodeSocketColor", "NodeSocketFloat"
WHITE = (1.0, 1.0, 1.0, 1.0)
FEEDS = "_ff_texture_feeds"  # on an artist's node: {texture input name: output identifier}
INPUTS = (S.TEXTURE_COLOR, S.TEXTURE_ALPHA)


def ensure_texture_group(mode: str, groups: Groups) -> bpy.types.NodeTree:
    return groups.build("texture:" + mode, VERSION, lambda: _build(mode))


def _build(mode: str) -> bpy.types.NodeTree:
    tree, g, gi, go = new_group(f"FF Texture {mode.title()}",
                                [(S.COLOR, C, WHITE), (S.TEXTURE_COLOR, C, WHITE), (S.TEXTURE_ALPHA, F, 1.0)],
                                [(S.COLOR, C)])
    lit = gi.outputs[S.COLOR]
    ct = g.vmath("MAXIMUM", g.vmath("MINIMUM", gi.outputs[S.TEXTURE_COLOR], (1.0, 1.0, 1.0)), (0.0, 0.0, 0.0))
    if mode == "MODULATE":
        out = g.vmath("MULTIPLY", lit, ct)
    elif mode == "REPLACE":
        out = ct
    elif mode == "DECAL":
        at = g.math("MAXIMUM", g.math("MINIMUM", gi.outputs[S.TEXTURE_ALPHA], 1.0), 0.0)
        out = g.vmath("ADD", lit, g.vmath("SCALE", g.vmath("SUBTRACT", ct, lit), scale=at))
    elif mode == "ADD":
        out = g.vmath("ADD", lit, ct)
    else:
        raise ValueError(f"unknown texture mode {mode!r}")
    g.feed(go.inputs[S.COLOR], out)
    return tree


def remember_links(tree: bpy.types.NodeTree) -> None:
    """Record, on the artist's nodes, what feeds the generated texture
    node now (the links as they are are the truth: an unlinked texture is
    forgotten).  Without a generated texture node, the records stay."""
    texture = [n for n in tree.nodes if n.get(TAG) == GENERATED and n.get(SLOT) == "Texture"]
    if not texture:
        return
    feeds: dict[bpy.types.Node, dict[str, str]] = {}
    for name in INPUTS:
        for link in texture[0].inputs[name].links:
            if link.from_node.get(TAG) is None:
                feeds.setdefault(link.from_node, {})[name] = link.from_socket.identifier
    for node in tree.nodes:
        if FEEDS in node and node not in feeds:
            del node[FEEDS]
    for node, wanted in feeds.items():
        node[FEEDS] = wanted


def relink(tree: bpy.types.NodeTree, texture: bpy.types.Node, replace: bool = False) -> None:
    """Link the artist's remembered texture outputs into ``texture`` (over
    what is linked there now, with ``replace``)."""
    for node in tree.nodes:
        wanted = node.get(FEEDS)
        if node.get(TAG) is not None or not hasattr(wanted, "keys"):
            continue
        for name in INPUTS:
            identifier = wanted.get(name)
            output = next((o for o in node.outputs if o.identifier == identifier), None)
            if output is not None and (replace or not texture.inputs[name].is_linked):
                tree.links.new(output, texture.inputs[name])

"""The GL texture environment as one small group per mode.

GL 2.1 table 3.22 combines the lit (primary) colour Cf with the texture's
colour Ct and alpha At: MODULATE Cf Ct, REPLACE Ct, DECAL Cf (1 - At) + Ct At,
ADD Cf + Ct.  An RGB texture is one whose alpha is 1 (the unlinked default).
The texture inputs are clamped to [0, 1], the range a GL texture holds.

The texture itself is whatever the artist links into the generated
"Texture" node's inputs (labelled so in the editor: ``LABEL``); the links are remembered on the artist's node by a
tag (``FEEDS``), so a rebuild, or turning the lighting off and on again,
links it once more.
"""

from __future__ import annotations

import bpy

from .graph import new_group
from ..core.sockets import S
from .tags import GENERATED, HOLDER, TAG, Groups

VERSION = 2  # 2: the alpha's clamp takes a NaN to 1 on every Blender
C, F = "NodeSocketColor", "NodeSocketFloat"
WHITE = (1.0, 1.0, 1.0, 1.0)
#: on an artist's node: {"material": the material, texture input name: {"output": identifier, "muted": 0 or 1}}
FEEDS = "_ff_texture_feeds"
INPUTS = (S.TEXTURE_COLOR, S.TEXTURE_ALPHA)
TEXTURE_HOLDER = "Texture"
#: What the editor shows on the generated Texture node (the README's name for it).
LABEL = "Texture"


def ensure_texture_group(mode: str, groups: Groups, alpha: bool = False) -> bpy.types.NodeTree:
    """The mode's group; with ``alpha`` (the alpha test reads the texture's
    alpha) one that also gives that alpha clamped, ``Texture Alpha``."""
    suffix = ":alpha" if alpha else ""
    return groups.build("texture:" + mode + suffix, VERSION, lambda: _build(mode, alpha))


def _build(mode: str, alpha: bool = False) -> bpy.types.NodeTree:
    tree, g, gi, go = new_group(f"FF Texture {mode.title()}" + (" Alpha" if alpha else ""),
                                [(S.COLOR, C, WHITE), (S.TEXTURE_COLOR, C, WHITE), (S.TEXTURE_ALPHA, F, 1.0)],
                                [(S.COLOR, C)] + ([(S.TEXTURE_ALPHA, F)] if alpha else []))
    lit = gi.outputs[S.COLOR]
    ct = g.clamp01(gi.outputs[S.TEXTURE_COLOR])
    if mode == "MODULATE":
        out = g.vmath("MULTIPLY", lit, ct)
    elif mode == "REPLACE":
        out = ct
    elif mode == "DECAL":
        at = g.clamp01_float(gi.outputs[S.TEXTURE_ALPHA])
        out = g.vmath("ADD", lit, g.vmath("SCALE", g.vmath("SUBTRACT", ct, lit), scale=at))
    elif mode == "ADD":
        out = g.vmath("ADD", lit, ct)
    else:
        raise ValueError(f"unknown texture mode {mode!r}")
    g.feed(go.inputs[S.COLOR], out)
    if alpha:
        g.feed(go.inputs[S.TEXTURE_ALPHA], g.math("MAXIMUM", g.math("MINIMUM", gi.outputs[S.TEXTURE_ALPHA], 1.0), 0.0))
    return tree


def add_texture_node(g, mode: str, groups: Groups, alpha: bool = False) -> bpy.types.Node:
    """The generated Texture node (its mode's group) in the graph ``g``
    builds, labelled "Texture" as the editor shows it; the artist links
    the texture into its Texture Color and Texture Alpha inputs."""
    node = g.group(ensure_texture_group(mode, groups, alpha), TEXTURE_HOLDER, holder=TEXTURE_HOLDER)
    node.label = LABEL
    return node


def texture_node(tree: bpy.types.NodeTree) -> bpy.types.Node | None:
    """The generated Texture node of a material's tree, if any."""
    return next((n for n in tree.nodes if n.get(TAG) == GENERATED and n.get(HOLDER) == TEXTURE_HOLDER), None)


def records(node: bpy.types.Node, material: bpy.types.Material) -> dict:
    """The texture inputs ``node`` feeds in ``material``, by input name:
    {"output": identifier, "muted": 0 or 1}.  A record made for another
    material (the node copied there) is not this one's."""
    feeds = node.get(FEEDS)
    if node.get(TAG) is not None or not hasattr(feeds, "keys") or feeds.get("material") != material:
        return {}
    return {name: feeds[name] for name in INPUTS if hasattr(feeds.get(name), "keys")}


def remember_links(material: bpy.types.Material) -> None:
    """Record, on the artist's nodes, what feeds the generated Texture node
    now (the links as they are are the truth: an unlinked texture is
    forgotten, a muted link is remembered muted).  Without a generated
    Texture node, or with a damaged one, the records stay as they were."""
    tree = material.node_tree
    texture = texture_node(tree)
    if texture is None or any(name not in texture.inputs for name in INPUTS):
        return
    feeds: dict[bpy.types.Node, dict] = {}
    for name in INPUTS:
        for link in texture.inputs[name].links:
            if link.from_node.get(TAG) is None:
                feeds.setdefault(link.from_node, {"material": material})[name] = {
                    "output": link.from_socket.identifier, "muted": int(link.is_muted)}
    for node in tree.nodes:
        if node not in feeds and records(node, material):
            del node[FEEDS]
    for node, wanted in feeds.items():
        current = node.get(FEEDS)
        if not hasattr(current, "to_dict") or current.to_dict() != wanted:  # written only when it changed
            node[FEEDS] = wanted


def remember(material: bpy.types.Material, feeds: dict[str, tuple[bpy.types.Node, str]]) -> None:
    """Make ``feeds`` (texture input name -> the artist's node and output
    identifier) the material's whole texture, forgetting what fed it
    before, and link it where the Texture node exists."""
    tree = material.node_tree
    for node in tree.nodes:
        if records(node, material):
            del node[FEEDS]
    for name, (node, identifier) in feeds.items():
        kept = records(node, material)
        node[FEEDS] = {"material": material, **kept, name: {"output": identifier, "muted": 0}}
    texture = texture_node(tree)
    if texture is not None and all(name in texture.inputs for name in INPUTS):
        for name in INPUTS:
            for link in list(texture.inputs[name].links):
                tree.links.remove(link)
        relink(material, texture)


def relink(material: bpy.types.Material, texture: bpy.types.Node) -> None:
    """Link the artist's remembered texture outputs into ``texture``, muted
    where they were (the first node by name, should two claim an input)."""
    tree = material.node_tree
    for node in sorted(tree.nodes, key=lambda n: n.name):
        for name, record in records(node, material).items():
            output = next((o for o in node.outputs if o.identifier == record.get("output")), None)
            if output is not None and name in texture.inputs and not texture.inputs[name].is_linked:
                link = tree.links.new(output, texture.inputs[name])
                link.is_muted = bool(record.get("muted", 0))

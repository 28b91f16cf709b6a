"""The generated Material Outputs, per engine, beside the artist's.

Blender picks, per engine, an output of that exact target over an ALL one,
then the active one, then the first.  The generated lighting feeds an
output of its own, made active; where the artist has outputs for one
engine (Cycles or EEVEE), or the OSL shader feeds Cycles apart, there is a
generated output per engine.  The artist's active output is tagged when the
generated one takes over (a tag survives a rename) and made active again
when the lighting is turned off.
"""

from __future__ import annotations

import bpy

from ..core.plan import COLOR
from . import osl
from .emit import socket_default
from .graph import Graph
from .tags import ARTIST_OUTPUT, BUILDING, GENERATED, HOLDER, generated_nodes, tag_of

ENGINE_TARGETS = {"CYCLES", "EEVEE"}


def artist_outputs(tree: bpy.types.NodeTree) -> dict[str, list[bpy.types.Node]]:
    outputs: dict[str, list[bpy.types.Node]] = {}
    for node in tree.nodes:
        if node.bl_idname == "ShaderNodeOutputMaterial" and tag_of(node) not in (GENERATED, BUILDING):
            outputs.setdefault(node.target, []).append(node)
    return outputs


def contested(tree: bpy.types.NodeTree) -> list[str]:
    """The engines for which the artist has an output of that exact target
    (Blender prefers it there over any other)."""
    return sorted(artist_outputs(tree).keys() & ENGINE_TARGETS)


def primary_target(tree: bpy.types.NodeTree) -> str:
    """The output target the generated outputs are checked and activated by:
    one per engine where the artist's outputs contest them or the OSL shader
    feeds Cycles apart, else one for all."""
    engines = contested(tree)
    if engines:
        return engines[0]
    return "CYCLES" if any(n.get(HOLDER) == osl.SCRIPT_HOLDER for n in generated_nodes(tree)) else "ALL"


def output_emission(g: Graph, colour, script: bpy.types.Node | None = None, passes=None,
                    blend: str = "OPAQUE", alpha=None) -> None:
    """``colour`` as emission into the generated outputs (Cycles' from the
    OSL ``script`` where there is one).  Blender picks, per engine, an
    output of that exact target over an ALL one, then the active one, then
    the first; only one output per tree is active, so where the artist has
    engine outputs there is one per engine, the contested one made active
    at the end of the build.  With the alpha test's ``passes`` (1 where
    the fragment passes, 0 where GL discards it) a Transparent BSDF is
    mixed in where it fails: what is behind shows through.  A ``blend``
    (``alpha``: the fragment's, where it reads it) is ``blended``'s."""
    emission = None
    if blend != "MULTIPLY":  # (Multiply gives no light of its own)
        emission = g.node("ShaderNodeEmission", "Emission")
        emission.inputs["Strength"].default_value = 1.0
        g.feed(emission.inputs["Color"], socket_default(COLOR, colour) if isinstance(colour, tuple) else colour)
    shader = emission.outputs[0] if emission is not None and blend == "OPAQUE" else \
        blended(g, blend, emission, colour, alpha)
    if passes is not None:
        transparent = g.node("ShaderNodeBsdfTransparent", "Discarded")
        mix = g.node("ShaderNodeMixShader", "Alpha Test")
        g.feed(mix.inputs[0], passes)
        g.feed(mix.inputs[1], transparent.outputs[0])
        g.feed(mix.inputs[2], shader)
        shader = mix.outputs[0]
    engines = contested(g.tree)
    for target in ["ALL"] if not engines and script is None else sorted(ENGINE_TARGETS):
        output = g.node("ShaderNodeOutputMaterial", "Output" if target == "ALL" else f"Output {target}")
        output.target = target
        surface = script.outputs[osl.OUTPUT] if script is not None and target == "CYCLES" else shader
        g.feed(output.inputs["Surface"], surface)


def blended(g: Graph, blend: str, emission: bpy.types.Node | None, colour, alpha):
    """GL's blend of the fragment C over what is behind it, D, as Cycles'
    transparency gives it: at each surface along the ray an emission E and
    a transparency T give E + T D, which is GL's back-to-front result for
    each blend: Alpha a C + (1 - a) D (a Mix Shader), Add C + D and
    Premultiplied C + (1 - a) D (an Add Shader), Multiply C D (a
    Transparent BSDF of colour C)."""
    transparent = g.node("ShaderNodeBsdfTransparent", "Behind")
    if emission is None:  # Multiply
        g.feed(transparent.inputs["Color"], socket_default(COLOR, colour) if isinstance(colour, tuple) else colour)
        return transparent.outputs[0]
    if blend == "ALPHA":
        mix = g.node("ShaderNodeMixShader", "Blend")
        g.feed(mix.inputs[0], alpha)
        g.feed(mix.inputs[1], transparent.outputs[0])
        g.feed(mix.inputs[2], emission.outputs[0])
        return mix.outputs[0]
    if blend == "PREMULTIPLIED":
        g.feed(transparent.inputs["Color"], g.math("SUBTRACT", 1.0, alpha, name="One Minus Alpha"))
    add = g.node("ShaderNodeAddShader", "Blend")
    g.feed(add.inputs[0], emission.outputs[0])
    g.feed(add.inputs[1], transparent.outputs[0])
    return add.outputs[0]


def remember_artist_output(tree: bpy.types.NodeTree) -> None:
    """Tag the artist's active output, once, before the generated outputs
    take over (a tag survives the artist renaming it)."""
    artist = [n for nodes in artist_outputs(tree).values() for n in nodes]
    if any(ARTIST_OUTPUT in n for n in artist):
        return
    active = next((n for n in artist if n.is_active_output), None)
    if active is not None:
        active[ARTIST_OUTPUT] = True


def restore_artist_output(tree: bpy.types.NodeTree) -> None:
    """Make the artist's tagged output active again, and untag it."""
    for node in tree.nodes:
        if ARTIST_OUTPUT in node:
            if node.bl_idname == "ShaderNodeOutputMaterial":
                node.is_active_output = True
            del node[ARTIST_OUTPUT]

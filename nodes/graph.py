"""Terse node-tree building: math on sockets, constants set in place.

Every helper takes either an output socket (linked) or a plain value (set as
the input's default), so builders read like the formulas they implement.
Each node creation, link or socket write costs Blender an update of the
whole tree (it grows with the tree: about 25 us on an empty material, 85 us
on a built one), so inputs left at ``None`` are not written at all, a
graph can hold its links back until its nodes and numbers are in
(``deferred``), and vectors and colours go in without an update
(``set_vector``).
"""

from __future__ import annotations

import struct
from typing import Any

import bpy

from .tags import HOLDER, TAG, created

Socket = Any  # bpy.types.NodeSocket, a constant or a Number


class Number:
    """A number written at sync (or driven) into the input it feeds, the
    plan's (holder, name) (``core.plan.numbers``): that input is left at its
    default and its node tagged with ``holder``, where the sync finds the
    input by ``name`` (an input's name, or its index)."""

    __slots__ = ("holder", "name")

    def __init__(self, holder: str, name: str | int):
        self.holder, self.name = holder, name


def set_vector(socket: bpy.types.NodeSocket, values) -> None:
    """Write a socket's vector or colour in place, without the tree update
    an assignment costs (the caller tags the tree for update once,
    ``NodeTree.update_tag``, after its writes); a value Blender gives as a
    mathutils vector is assigned."""
    current = socket.default_value
    if hasattr(current, "foreach_set"):
        current.foreach_set(tuple(values))
    else:
        socket.default_value = values


class Graph:
    def __init__(self, tree: bpy.types.NodeTree, prefix: str = "", parent: bpy.types.Node | None = None,
                 origin: tuple[float, float] = (0.0, 0.0), tag: str | None = None, deferred: bool = False):
        self.tree = tree
        self.prefix = prefix
        self.parent = parent
        self.origin = origin
        self.tag = tag
        self.named: list[tuple[bpy.types.Node, str]] = []  # display names, to set again after a swap
        self._column = 0
        #: links held back until ``link_deferred`` (``deferred``): each costs
        #: an update of the whole tree, cheaper once the nodes are all in
        self._links: list[tuple[bpy.types.NodeSocket, bpy.types.NodeSocket]] | None = [] if deferred else None

    def node(self, idname: str, name: str | None = None, holder: str | None = None, **props) -> bpy.types.Node:
        """A new node, tagged when the graph has a tag; only ``name`` d
        nodes are renamed (with the prefix: a display name, Blender adds a
        suffix if it is taken).  ``holder`` marks a node whose inputs carry
        numbers written at sync."""
        node = self.tree.nodes.new(idname)
        if self.tag is not None:
            node[TAG] = self.tag
        if holder is not None:
            node[HOLDER] = holder
        if name:
            if self._links is None:  # a deferred graph's caller names its nodes once they are swapped in
                node.name = self.prefix + name
            self.named.append((node, self.prefix + name))
        for key, value in props.items():
            setattr(node, key, value)
        if self.parent is not None:
            node.parent = self.parent
        node.location = (self.origin[0] + self._column * 180.0, self.origin[1] - (self._column % 6) * 140.0)
        self._column += 1
        return node

    def feed(self, socket_in: bpy.types.NodeSocket, value: Socket) -> None:
        if isinstance(value, bpy.types.NodeSocket):
            self._link(value, socket_in)
        elif isinstance(value, Number):
            node = socket_in.node
            at = list(node.inputs).index(socket_in) if isinstance(value.name, int) else socket_in.name
            if at != value.name:  # a node of its own, the number in its second input
                carrier = self.node("ShaderNodeVectorMath", holder=value.holder, operation="ADD")
                self._link(carrier.outputs[0], socket_in)
            else:
                node[HOLDER] = value.holder
        elif isinstance(value, tuple) and self._links is not None:
            set_vector(socket_in, value)  # the links still to come update the tree
        elif value is not None:
            socket_in.default_value = value

    def _link(self, source: bpy.types.NodeSocket, target: bpy.types.NodeSocket) -> None:
        if self._links is not None:
            self._links.append((source, target))
        else:
            self.tree.links.new(source, target)

    def link_deferred(self) -> None:
        """Make the links held back (a deferred graph), in order."""
        links, self._links = self._links or [], None
        for source, target in links:
            self.tree.links.new(source, target)

    def math(self, op: str, a: Socket, b: Socket = None, c: Socket = None, name: str | None = None) -> Socket:
        """Unused inputs keep Blender's default (0.5): pass every input ``op`` reads."""
        node = self.node("ShaderNodeMath", name, operation=op)
        for socket, value in zip(node.inputs, (a, b, c)):
            self.feed(socket, value)
        return node.outputs[0]

    def vmath(self, op: str, a: Socket, b: Socket = None, scale: Socket = None,
              name: str | None = None, holder: str | None = None, c: Socket = None) -> Socket:
        """Unused inputs keep Blender's defaults ((0, 0, 0) and scale 1);
        ``c`` is MULTIPLY_ADD's addend."""
        node = self.node("ShaderNodeVectorMath", name, holder, operation=op)
        self.feed(node.inputs[0], a)
        self.feed(node.inputs[1], b)
        self.feed(node.inputs[2], c)
        self.feed(node.inputs[3], scale)
        scalar = op in {"DOT_PRODUCT", "LENGTH", "DISTANCE"}
        return node.outputs[1] if scalar else node.outputs[0]

    def clamp01(self, vector: Socket, name: str | None = None, holder: str | None = None) -> Socket:
        """``vector`` clamped to [0, 1] per channel: Vector Math minimum, then
        maximum (the order the oracle's ``unit_range`` mirrors: a NaN comes
        out as 1 in Cycles' SVM)."""
        return self.vmath("MAXIMUM", self.vmath("MINIMUM", vector, (1.0, 1.0, 1.0)), (0.0, 0.0, 0.0),
                          name=name, holder=holder)

    def clamp01_float(self, value: Socket) -> Socket:
        """``value`` clamped to [0, 1] by Math minimum, then maximum, the
        bound the nodes' first input: a NaN comes out as 1, as from
        :meth:`clamp01`, on every Blender (with the value first, 5.0's
        Cycles keeps the NaN through both, where 4.5's gives 1)."""
        return self.math("MAXIMUM", 0.0, self.math("MINIMUM", 1.0, value))

    def group(self, node_tree: bpy.types.NodeTree, name: str, holder: str | None = None,
              **inputs: Socket) -> bpy.types.Node:
        node = self.node("ShaderNodeGroup", name, holder)
        node.node_tree = node_tree
        for key, value in inputs.items():
            self.feed(node.inputs[key], value)
        return node

    def transform(self, vector: Socket, kind: str, source: str, target: str) -> Socket:
        node = self.node("ShaderNodeVectorTransform", vector_type=kind,
                         convert_from=source, convert_to=target)
        self.feed(node.inputs[0], vector)
        return node.outputs[0]


def new_group(name: str, inputs: list[tuple[str, str, Any]],
              outputs: list[tuple[str, str]]) -> tuple[bpy.types.NodeTree, Graph, bpy.types.Node, bpy.types.Node]:
    """A new shader node group with the given interface.  Groups are never
    rebuilt in place: a replacement is built beside the old one and swapped
    in only once it is complete (``tags.Groups.adopt``)."""
    tree = bpy.data.node_groups.new(name, "ShaderNodeTree")
    created.append(tree)
    for sock_name, sock_type in outputs:
        tree.interface.new_socket(sock_name, in_out="OUTPUT", socket_type=sock_type)
    for sock_name, sock_type, default in inputs:
        item = tree.interface.new_socket(sock_name, in_out="INPUT", socket_type=sock_type)
        if default is not None:
            item.default_value = default
    graph = Graph(tree)
    group_in = graph.node("NodeGroupInput")
    group_out = graph.node("NodeGroupOutput")
    return tree, graph, group_in, group_out


def float32(x: float) -> float:
    return struct.unpack("f", struct.pack("f", float(x)))[0]


def holds(current, value) -> bool:
    """Whether a float32 socket already holds ``value`` (compared as stored)."""
    if isinstance(value, (int, float)):
        return current == float32(value)
    return tuple(current) == tuple(float32(x) for x in value)

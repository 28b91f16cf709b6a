"""The reusable fixed-function node groups.

Each group is one term of the plan (``core.plan.ARTIST_GROUPS``) emitted in
nodes, built once per file, tagged (``tags``) with its name and a version,
and reused by every material; a group from an older version is replaced by
a new one everywhere it is used.  A group of the artist's that happens to
have the same name is neither used nor touched.  Artists find them in the
Shader Editor's Add menu under "Fixed Function".
"""

from __future__ import annotations

import bpy

from ..core.plan import ARTIST_GROUPS
from .emit import SOCKET_TYPES, emit_outputs, interface
from .graph import new_group
from .tags import Groups

VERSION = 4
BUILDERS = ARTIST_GROUPS


def _build(name: str) -> bpy.types.NodeTree:
    program = ARTIST_GROUPS[name]()
    tree, g, gi, go = new_group(name, interface(program),
                                [(output, SOCKET_TYPES[type_]) for output, _value, type_ in program.outputs])
    results = emit_outputs(g, program, {socket.name: socket for socket in gi.outputs if socket.name})
    for output, socket in results.items():
        g.feed(go.inputs[output], socket)
    return tree


def ensure_group(name: str, groups: Groups | None = None) -> bpy.types.NodeTree:
    """The named group at the current version, found by its tag (built, or
    built anew beside an older version, when needed)."""
    groups = groups or Groups()
    return groups.build("group:" + name, VERSION, lambda: _build(name))

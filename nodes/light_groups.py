"""One lighting group per light *signature*, generated once and shared.

Mesa's fixed-function vertex program generates code per state key and
caches it; here the signature of a lit term (``LightKey.signature``: light
kind, which terms, model, and whether a gate multiplies it) selects a node
group holding the plan's light program (``core.plan.light_program``) in
plain Vector Math and Math nodes (``nodes.emit``).  A material then holds
one group node per light, chained: each adds its light's contribution to
the colour it receives.  Small material trees keep sync fast, since
Blender's per-node cost grows with the size of the tree.
"""

from __future__ import annotations

import bpy

from ..core.lighting import LightKey
from ..core.plan import light_program
from ..core.sockets import S
from .emit import emit, interface
from .graph import new_group
from .groups import VERSION
from .tags import Groups


def signature_inputs(key: LightKey, gated: bool = False) -> list[tuple[str, str, object]]:
    """The interface of a signature's group: surface, light frame, numbers."""
    return interface(light_program(key, gated))


def ensure_light_group(key: LightKey, groups: Groups, gated: bool = False) -> bpy.types.NodeTree:
    """The shared group of ``key``'s signature."""
    signature = key.signature
    tag = "signature:" + signature.code + (" Gate" if gated else "")
    return groups.build(tag, VERSION, lambda: _build(signature, gated))


def _build(key: LightKey, gated: bool) -> bpy.types.NodeTree:
    program = light_program(key, gated)
    tree, g, gi, go = new_group("FF Light " + key.code + (" Gated" if gated else ""), interface(program),
                                [(S.COLOR, "NodeSocketColor")])
    g.feed(go.inputs[S.COLOR], emit(g, program, {socket.name: socket for socket in gi.outputs if socket.name}))
    return tree

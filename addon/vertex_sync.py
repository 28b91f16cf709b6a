"""The per-vertex half of a sync, applied: each group of objects lit alike
(``sync_plan.VertexPlan``: which objects, each material's key and lights
as culling keeps them for those objects) gets its one generated Geometry
Nodes modifier group (``nodes.vertex_lighting``), and every other object
loses its modifier."""

from __future__ import annotations

import bpy

from ..nodes import vertex_lighting
from ..nodes.tags import Groups
from . import sync_plan

#: The generated groups' tree type (``tags.Groups``): the modifier groups and
#: the light signature groups they use.
TREE_TYPE = "GeometryNodeTree"


def intact(objects: dict, verify: bool = True) -> bool:
    """For the sync's shortcut: every object needing a modifier has one,
    last (and, with ``verify``, with every node its group and the groups it
    uses were built with; else its group's own node count), and no other
    object has one."""
    needed = {o for o in objects if isinstance(o, bpy.types.Object) and o.library is None}
    for obj in bpy.data.objects:
        mods = vertex_lighting.generated_modifiers(obj)
        if obj.library is not None:
            continue
        if (obj in needed) != bool(mods):
            return False
        if mods and (len(mods) != 1 or obj.modifiers[-1] != mods[0] or not mods[0].show_render
                     or not (vertex_lighting.intact(mods[0].node_group) if verify else
                             mods[0].node_group.get(vertex_lighting.NODES) == len(mods[0].node_group.nodes))):
            return False
        built_for = mods[0].node_group.get(vertex_lighting.DEFAULT_ATTRIBUTE_PROP) if obj in needed else None
        if built_for is not None and built_for != vertex_lighting.default_attribute(obj):
            return False  # the mesh's default colour attribute, which a material may read, changed
    return True


def remove_modifiers(keep: set, among: set | None = None) -> int:
    """Take the generated modifier off the objects (``among`` them, when
    given) that are not to ``keep`` one; how many."""
    removed = 0
    for obj in bpy.data.objects if among is None else among:
        if obj.library is None and obj not in keep and vertex_lighting.remove(obj):
            removed += 1
    return removed


def apply(plan: sync_plan.VertexPlan, groups: Groups, report, among: set | None = None,
          verify: bool = True) -> None:
    """Give each group of objects lit alike its one modifier group, built
    where it was built for something else (``verify``: or is damaged), its
    numbers written (the signature groups come from ``groups``), and take
    the modifier off every other object (of those ``among``, when given);
    counts and a failure's message go to ``report`` (a ``sync.SyncReport``),
    a failed build leaving the previous modifiers."""
    for group in plan.groups:
        try:
            changed, written = vertex_lighting.ensure(group.objects, group.entries, groups, verify)
            report.rebuilt += changed
            report.values_written += written
        except Exception as error:  # noqa: BLE001 - a failed build leaves the previous modifiers
            listed = ", ".join(repr(o.name) for o in group.objects[:3]) + (
                f" and {len(group.objects) - 3} more" if len(group.objects) > 3 else "")
            plural = "s" if len(group.objects) > 1 else ""
            message = f"Object{plural} {listed}: per-vertex lighting: {type(error).__name__}: {error}"
            report.error = report.error or message
            report.messages.append(message)
    report.restored += remove_modifiers(plan.keep, among)

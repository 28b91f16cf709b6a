"""The per-vertex half of a sync: which objects need a generated
Geometry Nodes modifier (``nodes.vertex_lighting``) for their vertex-lit
materials, each object's lights as culling keeps them for that object
alone, and one group shared by objects lit alike."""

from __future__ import annotations

from dataclasses import dataclass, field

import bpy

from ..core.identity import LightRef
from ..core.lighting import material_key
from ..nodes import vertex_lighting
from ..nodes.tags import Groups
from .sync_plan import culled_lights, shade_model

#: The generated groups' tree type (``tags.Groups``): the modifier groups and
#: the light signature groups they use.
TREE_TYPE = "GeometryNodeTree"


@dataclass
class VertexUse:
    """An object that needs per-vertex colours: per material, the contexts
    and uses it renders with."""

    obj: bpy.types.Object
    materials: dict = field(default_factory=dict)  # material -> [(context, use)]


def vertex_objects(users: dict, shade_models: dict, among: set | None = None) -> dict:
    """The objects using a vertex-lit material (of those ``among``, when
    given), by object, with the uses each renders by (a message for one that
    cannot be lit per vertex, with why)."""
    found: dict = {}
    for material, model in shade_models.items():
        if model == "PIXEL":
            continue
        for context, uses in users.get(material, []):
            if context.scene.render.engine == "FIXED_FUNCTION":
                continue  # the render engine lights vertices itself: no modifier to evaluate each frame
            for use in uses:
                if among is not None and use.obj not in among:
                    continue
                if use.obj is None:
                    key = ("instance", material.name_full)
                    found.setdefault(key, f"Material {material.name!r} is lit per vertex on an object only "
                                          "Geometry Nodes instance: it has no vertex colours there (renders black)")
                    continue
                if use.obj.type != "MESH":
                    found.setdefault(("type", use.obj.name_full),
                                     f"Object {use.obj.name!r} is a {use.obj.type.lower()}, not a mesh: per-vertex "
                                     f"lighting (material {material.name!r}) needs a mesh; convert it to a mesh or "
                                     "shade the material per pixel (it renders black)")
                    continue
                entry = found.setdefault(use.obj, VertexUse(use.obj))
                entry.materials.setdefault(material, []).append((context, use))
    return found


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


def sync_objects(objects: dict, enabled: dict, vertex_params: dict, lights: dict, sources: dict,
                 placed: dict, threshold: float, specialize: bool, groups: Groups, report,
                 among: set | None = None, verify: bool = True) -> None:
    """Each object's modifier lights its corners for its vertex-lit
    materials, with the lights culling keeps for that object alone (of the
    objects ``among``, when given; ``verify`` also checks every group's
    nodes; the signature groups come from ``groups``); counts and messages
    go to ``report`` (a ``sync.SyncReport``).
    Objects lit by a material with the same lights share its numbers
    (``vertex_lighting.Shared``), and objects lit alike (linked duplicates,
    say) share one group, whose numbers a colour edit writes once."""
    keep = set()
    shared: dict = {}  # objects lit by a material with the same lights: their numbers
    plans: dict[tuple, tuple[list, list]] = {}  # objects lit alike: (entries, objects)
    keys: dict = {}
    by_context: dict = {}
    models = {m: shade_model(m) for m in enabled}
    for obj, need in sorted(objects.items(), key=lambda item: str(item[0])
                            if not isinstance(item[0], bpy.types.Object) else item[0].name_full):
        if not isinstance(obj, bpy.types.Object):
            report.messages.append(need)
            continue
        if obj.library is not None or obj.override_library is not None:
            report.messages.append(f"Object {obj.name_full!r} is linked from a library: its per-vertex lighting "
                                   "modifier cannot be added")
            continue
        parts, fields = [], []
        default = vertex_lighting.default_attribute(obj)
        slots = obj.material_slots
        object_slots = tuple((i, slot.material.name_full if slot.material else "")
                             for i, slot in enumerate(slots) if slot.link == "OBJECT")
        last_slot = slots[-1].material.name_full if slots and slots[-1].material else ""
        for material, context_uses in sorted(need.materials.items(), key=lambda item: item[0].name_full):
            if material not in vertex_params:
                continue
            mparams, params = enabled[material], vertex_params[material]
            if any(c.instanced and any(pair[1] == obj.as_pointer() for pair in c.instanced) for c, _u in context_uses):
                message = (f"Object {obj.name!r} is also instanced (a collection instance): its per-vertex lighting "
                           "is computed where the object itself stands")
                if message not in report.messages:
                    report.messages.append(message)
            used: set[LightRef] = set()
            for context, use in context_uses:
                if id(context) not in by_context:
                    by_context[id(context)] = [lights[n] for n in context.lights]
                used |= culled_lights(mparams, [use], by_context[id(context)], placed, threshold)
            names = tuple(sorted(used))
            if (material, names) not in keys:  # objects with the same lights share the key (and its identity)
                keys[material, names] = material_key(mparams, [lights[n] for n in names], params, specialize)
            key = keys[material, names]
            kept = tuple(lk.name for lk in key.lights)
            by_object = mparams.tracked and mparams.color_source == "OBJECT"
            entry = dict(
                material=material, shade_model=models[material], key=key, params=mparams, scene=params,
                lights=tuple(lights[n] for n in kept), sources=tuple(sources[n] for n in kept),
                attribute=(mparams.color_attribute or default) if mparams.tracked and not by_object else "",
                object_slots=object_slots, slot_count=len(slots), last_slot=last_slot,
                default_attribute=default, colour_object=obj.name_full if by_object else "")
            alike = (material, key, kept)
            if alike not in shared:
                shared[alike] = vertex_lighting.Entry(**entry).share()
            parts.append((id(shared[alike]), entry["attribute"], entry["colour_object"]))
            fields.append(dict(entry, shared=shared[alike]))
        if fields:
            keep.add(obj)
            plan = (tuple(parts), default, object_slots, len(slots), last_slot)
            if plan not in plans:
                plans[plan] = ([vertex_lighting.Entry(**f) for f in fields], [])
            plans[plan][1].append(obj)
    for entries, group_objects in plans.values():  # objects lit alike share one group
        try:
            changed, written = vertex_lighting.ensure(group_objects, entries, groups, verify)
            report.rebuilt += changed
            report.values_written += written
        except Exception as error:  # noqa: BLE001 - a failed build leaves the previous modifiers
            listed = ", ".join(repr(o.name) for o in group_objects[:3]) + (
                f" and {len(group_objects) - 3} more" if len(group_objects) > 3 else "")
            plural = "s" if len(group_objects) > 1 else ""
            message = f"Object{plural} {listed}: per-vertex lighting: {type(error).__name__}: {error}"
            report.error = report.error or message
            report.messages.append(message)
    report.restored += remove_modifiers(keep, among)

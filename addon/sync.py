"""Bring every fixed-function material up to date with what renders.

One node tree is shared data: a material used by several scenes or view
layers holds the union of the lights each of them renders, and a light that
renders in some of them and not in others is *gated* by the rendering view
layer (``nodes.light_instances``).  So a sync reads every view layer that
renders, of every scene (``scene_state.render_contexts``).

A digest of everything a sync reads lets an unchanged file return at once.
Otherwise, per material, the state key (``core.lighting.material_key``)
decides whether the generated tree is rebuilt, and only numbers that differ
are written, so a second sync changes nothing.  Materials turned off get the
artist's output back.  A sync never raises into Blender: a failure is one
line in the report (``last_report``, shown in the panels) and the previous
tree stays.
"""

from __future__ import annotations

import contextlib
import hashlib
import sys
from dataclasses import dataclass, field, replace

import bpy

from ..core import culling
from ..core.lighting import LightParams, MaterialParams, SceneParams, material_key
from ..core.plan import chains
from ..nodes import drivers
from ..nodes import material as material_tree
from ..nodes import texture
from ..nodes import vertex_lighting
from ..nodes import osl
from ..nodes.light_instances import GATES_PROP, SEQUENTIAL_AFTER, ensure_light_instance
from ..nodes.tags import UID, Groups
from . import scene_state


@dataclass
class SyncReport:
    rebuilt: int = 0
    values_written: int = 0
    restored: int = 0
    groups_removed: int = 0
    messages: list[str] = field(default_factory=list)  # one line each: what was left alone, and why
    error: str | None = None

    @property
    def changed(self) -> bool:
        return bool(self.rebuilt or self.values_written or self.restored or self.groups_removed)

    def summary(self) -> str:
        text = (f"{self.rebuilt} rebuilt, {self.values_written} values written, "
                f"{self.restored} restored")
        return text if self.error is None else f"{text}; {self.error}"


_syncing = False
_deferred = 0
DIGEST_PROP = "_ff_sync_digest"
#: The messages of the full sync that wrote the digest, saved with it in the
#: file: a sync that finds nothing changed reports them again, also after
#: the file is reopened (what a file cannot render right is said every time).
MESSAGES_PROP = "_ff_sync_messages"
#: The last sync's report, for the panels.
last_report = SyncReport()


def sync_scene(scene: bpy.types.Scene, only: bpy.types.Material | None = None,
               verify: bool = False, edited: bpy.types.PropertyGroup | None = None) -> SyncReport:
    """Sync the materials ``scene`` (and every other scene) renders, or
    ``only`` that one.  ``verify`` (the Sync operator) also checks, when
    nothing changed, that every generated tree is intact and repairs it:
    the automatic syncs on each edit skip that walk over every node.
    The view layer is evaluated first, so that objects a script just moved
    are where culling reads them; ``edited`` (from an update callback) is
    the settings group just edited, whose values survive that evaluation
    (it would put an animated one back to its curve's value before the edit
    is keyed).  Re-entrant calls (from update handlers fired by the sync itself) and
    calls inside :func:`deferred` return an empty report.  Never raises: an
    error is reported in ``SyncReport.error``."""
    global _syncing, last_report
    if _syncing or _deferred:
        return SyncReport()
    _syncing = True
    try:
        report = _sync(scene, only, verify, edited)
    except Exception as error:  # noqa: BLE001 - nothing may reach Blender's update callbacks
        report = SyncReport(error=f"sync failed: {type(error).__name__}: {error}")
    finally:
        _syncing = False
    if report.error is not None:
        print(f"Fixed Function: {report.error}", file=sys.stderr)
    last_report = report
    return report


@contextlib.contextmanager
def deferred(scene: bpy.types.Scene, only: bpy.types.Material | None = None):
    """Edits made inside sync once, at the end (a preset writes six
    properties, each of which would sync)."""
    global _deferred
    _deferred += 1
    try:
        yield
    finally:
        _deferred -= 1
    if _deferred == 0:
        sync_scene(scene, only)


def _evaluate(scene: bpy.types.Scene, edited: bpy.types.PropertyGroup | None = None) -> None:
    """Bring matrix_world up to date: a script that just moved a light or an
    object has not had the depsgraph evaluate it yet, and culling reads it.
    The ``edited`` group's values are put back where the evaluation reset
    them from their animation."""
    names = [p.identifier for p in edited.bl_rna.properties if not p.is_readonly] if edited is not None else []
    values = {name: _value(getattr(edited, name)) for name in names}
    context_scene = bpy.context.scene
    layer = bpy.context.view_layer if context_scene == scene else scene.view_layers[0]
    layer.update()
    for name, value in values.items():
        if _value(getattr(edited, name)) != value:
            setattr(edited, name, value)


def _value(value):
    return tuple(value) if hasattr(value, "__len__") and not isinstance(value, str) else value


def writable(material: bpy.types.Material) -> bool:
    return material.library is None and material.override_library is None


def culled_lights(mparams: MaterialParams, uses: list, lights: list[LightParams],
                  placed: dict[str, culling.PlacedLight], threshold: float) -> set[str]:
    """The lights a material needs in one context: the union, over the
    objects using it, of the lights culling keeps for each."""
    if threshold <= 0.0 or not lights or any(use.sphere is None for use in uses):
        return {light.name for light in lights}
    order = [placed[light.name] for light in lights]
    kept: set[str] = set()
    for use in uses:
        centre, radius = use.sphere
        kept.update(light.name for light in culling.kept_lights(mparams, order, centre, radius, threshold))
    return kept


def _params_for(material: bpy.types.Material, scenes: list[bpy.types.Scene], scene: bpy.types.Scene,
                report: SyncReport) -> SceneParams:
    """The scene settings a material's tree follows: those of ``scene``
    when it uses the material, else of the first scene that does.  A
    global ambient that differs between them is driven per rendering
    scene; the structural flags cannot be, and are reported."""
    chosen = scene if scene in scenes or not scenes else scenes[0]
    params = scene_state.scene_params(chosen)
    others = [scene_state.scene_params(s) for s in scenes if s != chosen]
    flags = ("local_viewer", "two_sided", "clamp", "separate_specular")
    differing = [f for f in flags for o in others if getattr(o, f) != getattr(params, f)]
    if differing:
        report.messages.append(f"Material {material.name!r} is shared by scenes whose "
                               f"{', '.join(sorted(set(differing)))} differ: it follows {chosen.name!r}")
    varies = params.ambient_varies or any(o.ambient_varies or o.global_ambient != params.global_ambient
                                          for o in others)
    return replace(params, ambient_varies=varies)


def _sync(scene: bpy.types.Scene, only: bpy.types.Material | None, verify: bool,
          edited: bpy.types.PropertyGroup | None) -> SyncReport:
    report = SyncReport()
    _evaluate(scene, edited)
    contexts = scene_state.render_contexts()
    if not any(c.scene == scene for c in contexts):
        contexts.append(scene_state.gather(scene, scene.view_layers[0]))
    for context in contexts:
        report.messages.extend(p for p in context.problems if p not in report.messages)
    for each in sorted({c.scene for c in contexts}, key=lambda s: s.name_full):
        report.messages.extend(scene_state.shaping_limits(each))
    users: dict[bpy.types.Material, list] = {}
    for context in contexts:
        for mat, uses in context.users.items():
            users.setdefault(mat, []).append((context, uses))
    candidates = [only] if only is not None else list(users)
    candidates = [m for m in candidates if m.node_tree is not None]
    enabled = {m: scene_state.material_params(m) for m in candidates if m.fixed_function.enabled}
    stale = [m for m in candidates if m not in enabled and material_tree.has_generated(m)]
    shade_models = {m: _shade_model(m) for m in enabled}
    # The objects whose per-vertex modifiers this sync brings up to date:
    # every one, or (one material edited) those using it, whose modifier
    # lights all their vertex-lit materials together.
    affected = None if only is None else {use.obj for _c, uses in users.get(only, ()) for use in uses if use.obj}
    vertex_enabled = dict(enabled) if only is None else {
        m: scene_state.material_params(m) for m in users
        if m.fixed_function.enabled and _shade_model(m) != "PIXEL" and m.node_tree is not None
        and any(use.obj in affected for _c, uses in users[m] for use in uses)}
    vertex_objects = _vertex_objects(users, {m: _shade_model(m) for m in vertex_enabled}, affected)
    groups = Groups()
    if not enabled and not stale:
        report.groups_removed = groups.remove_unused() + osl.remove_unused_texts()  # a material deleted
        report.restored += _remove_vertex_modifiers(set(), affected)
        report.groups_removed += vertex_lighting.remove_unused_groups()
        return report

    sources = {name: src for c in contexts for name, src in c.lights.items()}
    lights = {name: scene_state.light_params(src, name) for name, src in sources.items()}
    specialize = scene.fixed_function.specialize
    threshold = scene_state.cull_threshold(scene)
    # Everything the result depends on (camera moves do not matter: they
    # reach the trees through Vector Transform nodes).  Unchanged inputs and
    # intact trees: nothing to do.
    with_osl = any(osl.shading_with_osl(c.scene) for c in contexts)
    digest = hashlib.sha1(repr((specialize, threshold, sorted(lights.items()), [
        (c.scene.name_full, scene_state.scene_params(c.scene), osl.shading_with_osl(c.scene), c.layer.name,
         list(c.lights),
         sorted((m.name_full, [(u.obj.name_full if u.obj else "", u.obj.type if u.obj else "", u.sphere)
                               for u in uses])
                for m, uses in c.users.items() if m in enabled)) for c in contexts],
        sorted((m.name_full, p, shade_models[m]) for m, p in enabled.items()),
        osl.unavailable() if with_osl else "")).encode()).hexdigest()
    check = (lambda m: material_tree.intact(m, groups)) if verify else material_tree.has_generated
    stored = scene.get(MESSAGES_PROP)
    if (only is None and not stale and scene.get(DIGEST_PROP) == digest and hasattr(stored, "__len__")
            and all(isinstance(m, str) for m in stored)
            and all(check(m) for m in enabled if writable(m)) and _vertex_intact(vertex_objects, verify)):
        report.messages = list(stored)  # still true: said again, as the panels keep showing them
        return report

    for material in stale:
        if writable(material):
            material_tree.restore(material)
            report.restored += 1
    placed = {name: culling.PlacedLight(light, None) for name, light in lights.items()} if threshold > 0.0 else {}
    gates: dict[str, tuple[str, bpy.types.NodeTree]] = {}  # uid -> (light, its gated group)
    vertex_params: dict[bpy.types.Material, SceneParams] = {}
    for material, mparams in sorted(enabled.items(), key=lambda item: item[0].name_full):
        if not writable(material):
            what = "is a library override" if material.override_library is not None else "is linked from a library"
            report.messages.append(f"Material {material.name_full!r} {what}: read, not rebuilt")
            continue
        report.messages.extend(scene_state.shaping_limits(material))
        uses_by_context = users.get(material, [])
        used: set[str] = set()
        for context, uses in uses_by_context if shade_models[material] == "PIXEL" else ():  # (per vertex: the
            used |= culled_lights(mparams, uses, [lights[n] for n in context.lights], placed, threshold)  # modifier's)
        used_lights = [lights[n] for n in sorted(used)]
        gated = {n for n in used if any(n not in c.lights for c, _ in uses_by_context)}
        scenes = sorted({c.scene for c, _ in uses_by_context}, key=lambda s: s.name_full)
        params = _params_for(material, scenes, scene, report)
        key = material_key(mparams, used_lights, params, specialize)
        emit = None
        if shade_models[material] != "PIXEL":  # lit per vertex: the tree reads the corner colours
            separate = vertex_lighting.separate_specular(mparams, params)
            key = vertex_lighting.shader_key(key, shade_models[material], separate)
            emit, gated = vertex_lighting.emit_material, set()
            vertex_params[material] = params
        use_osl = _osl_for(material, scenes, key, sources, gated, report, per_vertex=emit is not None)
        try:
            texture.remember_links(material)  # what the artist linked into the Texture node, kept for a rebuild
            values = ({} if emit is not None else
                      drivers.material_numbers(key, mparams, used_lights, params, material, sources))
            numbers = drivers.digest(values)
            if (material.get(material_tree.KEY_PROP) != material_tree.build_digest(material, key, sources, gated,
                                                                                   use_osl)
                    or not material_tree.intact(material, groups)):
                report.values_written += material_tree.build(material, key, sources, gated, groups, emit, use_osl,
                                                             values, numbers)
                report.rebuilt += 1
            report.values_written += material_tree.write_values(material, values, numbers)
        except Exception as error:  # noqa: BLE001 - one material's failure leaves its previous tree
            message = f"Material {material.name!r}: {type(error).__name__}: {error} (previous tree kept)"
            report.error = report.error or message
            report.messages.append(message)
            continue
        sequential = len(key.lights) > SEQUENTIAL_AFTER
        primary, secondary = chains(key)
        for _slot, lk in primary + secondary:
            if lk.name in gated:
                tree = ensure_light_instance(sources[lk.name], lk, groups, sequential, True)
                gates[tree[UID]] = (lk.name, tree)
    _write_gates(contexts, gates, report)
    for material in vertex_enabled.keys() - vertex_params.keys():  # lit on an edited material's objects
        scenes = sorted({c.scene for c, _ in users.get(material, [])}, key=lambda s: s.name_full)
        vertex_params[material] = _params_for(material, scenes, scene, report)
    _sync_vertex_objects(vertex_objects, vertex_enabled, vertex_params, lights, sources, placed, threshold,
                         specialize, report, affected, verify)
    report.groups_removed = groups.remove_unused()
    report.groups_removed += vertex_lighting.remove_unused_groups()
    if report.rebuilt or report.restored:
        report.groups_removed += osl.remove_unused_texts()
    if only is None and report.error is None and scene.library is None:  # a failed material is tried again
        scene[DIGEST_PROP] = digest
        stored = scene.get(MESSAGES_PROP)
        if stored is None or list(stored) != report.messages:
            scene[MESSAGES_PROP] = list(report.messages)
    return report


def _osl_for(material: bpy.types.Material, scenes: list[bpy.types.Scene], key, sources: dict, gated: set[str],
             report: SyncReport, per_vertex: bool = False) -> bool:
    """Whether the material gets the OSL shader for Cycles: some scene using
    it renders with OSL on the CPU and none renders Cycles without it (SVM
    renders a Script node black), the shader fits (``osl.too_big``), and the
    compiler is there.  Where OSL was wanted and the tree alone renders,
    the material says why (``osl.NODE_TREE_ONLY``)."""
    reason = ""
    if not any(osl.shading_with_osl(s) for s in scenes):
        pass
    elif any(s.render.engine == "CYCLES" and not osl.shading_with_osl(s) for s in scenes):
        reason = "shared by scenes rendering Cycles with and without OSL"
    elif per_vertex:
        reason = "lit per vertex, its tree reads the corners' colours"
    elif key.color_material != "NONE" or key.texture != "NONE":
        reason = "glColor and textures are not in the OSL shader"
    else:
        reason = osl.too_big(key, [lk.name in gated or sources[lk.name].toggles for lk in key.lights])
        if not reason and osl.unavailable():
            reason = f"the OSL shader cannot be compiled here ({osl.unavailable()})"
    if reason:
        report.messages.append(f"Material {material.name!r}: {reason}: node tree only")
        if material.get(osl.NODE_TREE_ONLY) != reason:
            material[osl.NODE_TREE_ONLY] = reason
    elif osl.NODE_TREE_ONLY in material:
        del material[osl.NODE_TREE_ONLY]
    return not reason and any(osl.shading_with_osl(s) for s in scenes)


def _write_gates(contexts: list, gates: dict[str, tuple], report: SyncReport) -> None:
    """Each view layer's gate values: 1 where the gated light renders.  A
    custom property tags nothing for evaluation, so the gated groups are
    tagged where a value changed (the viewport then reads the new gate)."""
    changed: set[str] = set()
    for context in contexts:
        current = context.layer.get(GATES_PROP)
        values = current.to_dict() if hasattr(current, "to_dict") else {}
        wanted = dict(values)
        wanted.update({uid: 1.0 if name in context.lights else 0.0 for uid, (name, _tree) in gates.items()})
        if wanted != values:
            context.layer[GATES_PROP] = wanted
            changed.update(uid for uid in wanted if wanted[uid] != values.get(uid))
            report.values_written += 1
    for uid in changed & gates.keys():
        gates[uid][1].update_tag()


# --------------------------------------------------------------------------
# Per-vertex lighting: the objects' generated modifiers


def _shade_model(material: bpy.types.Material) -> str:
    model = getattr(material.fixed_function, "shade_model", "PIXEL")
    return model if model in vertex_lighting.VERTEX_MODELS else "PIXEL"


@dataclass
class _VertexUse:
    """An object that needs per-vertex colours: per material, the contexts
    and uses it renders with."""

    obj: bpy.types.Object
    materials: dict = field(default_factory=dict)  # material -> [(context, use)]


def _vertex_objects(users: dict, shade_models: dict, among: set | None = None) -> dict:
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
                entry = found.setdefault(use.obj, _VertexUse(use.obj))
                entry.materials.setdefault(material, []).append((context, use))
    return found


def _vertex_intact(vertex_objects: dict, verify: bool = True) -> bool:
    """For the sync's shortcut: every object needing a modifier has one,
    last (and, with ``verify``, with every node its group and the groups it
    uses were built with; else its group's own node count), and no other
    object has one."""
    needed = {o for o in vertex_objects if isinstance(o, bpy.types.Object) and o.library is None}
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



def _remove_vertex_modifiers(keep: set, among: set | None = None) -> int:
    """Take the generated modifier off the objects (``among`` them, when
    given) that are not to ``keep`` one."""
    removed = 0
    for obj in bpy.data.objects if among is None else among:
        if obj.library is None and obj not in keep and vertex_lighting.remove(obj):
            removed += 1
    return removed


def _sync_vertex_objects(vertex_objects: dict, enabled: dict, vertex_params: dict, lights: dict, sources: dict,
                         placed: dict, threshold: float, specialize: bool, report: SyncReport,
                         among: set | None = None, verify: bool = True) -> None:
    """Each object's modifier lights its corners for its vertex-lit
    materials, with the lights culling keeps for that object alone (of the
    objects ``among``, when given; ``verify`` also checks every group's
    nodes).  Objects lit by a material with the same lights share its
    numbers (``vertex_lighting.Shared``), and objects lit alike (linked
    duplicates, say) share one group, whose numbers a colour edit writes
    once."""
    keep = set()
    shared: dict = {}  # objects lit by a material with the same lights: their numbers
    plans: dict[tuple, tuple[list, list]] = {}  # objects lit alike: (entries, objects)
    keys: dict = {}
    by_context: dict = {}
    models = {m: _shade_model(m) for m in enabled}
    for obj, need in sorted(vertex_objects.items(), key=lambda item: str(item[0])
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
            used: set[str] = set()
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
    for entries, objects in plans.values():  # objects lit alike share one group
        try:
            changed, written = vertex_lighting.ensure(objects, entries, verify)
            report.rebuilt += changed
            report.values_written += written
        except Exception as error:  # noqa: BLE001 - a failed build leaves the previous modifiers
            names = ", ".join(repr(o.name) for o in objects[:3]) + (f" and {len(objects) - 3} more" if len(objects) > 3 else "")
            message = f"Object{'s' if len(objects) > 1 else ''} {names}: per-vertex lighting: {type(error).__name__}: {error}"
            report.error = report.error or message
            report.messages.append(message)
    report.restored += _remove_vertex_modifiers(keep, among)

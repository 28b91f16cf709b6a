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
from dataclasses import dataclass, field

import bpy

from ..core import culling
from ..core.lighting import LightParams, MaterialParams, SceneParams, material_key
from ..nodes import material as material_tree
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
#: The last sync's report, for the panels.
last_report = SyncReport()
#: The messages of the last full sync, with its digest: a sync that finds
#: nothing changed reports them again.
_last_messages: list = [None, []]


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
    flags = ("local_viewer", "two_sided", "clamp")
    differing = [f for f in flags for o in others if getattr(o, f) != getattr(params, f)]
    if differing:
        report.messages.append(f"Material {material.name!r} is shared by scenes whose "
                               f"{', '.join(sorted(set(differing)))} differ: it follows {chosen.name!r}")
    varies = params.ambient_varies or any(o.ambient_varies or o.global_ambient != params.global_ambient
                                          for o in others)
    return SceneParams(params.global_ambient, params.local_viewer, params.two_sided, params.clamp, varies)


def _sync(scene: bpy.types.Scene, only: bpy.types.Material | None, verify: bool,
          edited: bpy.types.PropertyGroup | None) -> SyncReport:
    report = SyncReport()
    _evaluate(scene, edited)
    contexts = scene_state.render_contexts()
    if not any(c.scene == scene for c in contexts):
        contexts.append(scene_state.gather(scene, scene.view_layers[0]))
    for context in contexts:
        report.messages.extend(p for p in context.problems if p not in report.messages)
    users: dict[bpy.types.Material, list] = {}
    for context in contexts:
        for mat, uses in context.users.items():
            users.setdefault(mat, []).append((context, uses))
    candidates = [only] if only is not None else list(users)
    candidates = [m for m in candidates if m.node_tree is not None]
    enabled = {m: scene_state.material_params(m) for m in candidates if m.fixed_function.enabled}
    stale = [m for m in candidates if m not in enabled and material_tree.has_generated(m)]
    groups = Groups()
    if not enabled and not stale:
        report.groups_removed = groups.remove_unused() + osl.remove_unused_texts()  # a material deleted
        return report

    sources = {name: src for c in contexts for name, src in c.lights.items()}
    lights = {name: scene_state.light_params(src, name) for name, src in sources.items()}
    specialize = scene.fixed_function.specialize
    threshold = scene_state.cull_threshold(scene)
    # Everything the result depends on (camera moves do not matter: they
    # reach the trees through Vector Transform nodes).  Unchanged inputs and
    # intact trees: nothing to do.
    digest = hashlib.sha1(repr((specialize, threshold, sorted(lights.items()), [
        (c.scene.name_full, scene_state.scene_params(c.scene), osl.shading_with_osl(c.scene), c.layer.name,
         list(c.lights),
         sorted((m.name_full, [(u.obj.name_full if u.obj else "", u.sphere) for u in uses])
                for m, uses in c.users.items() if m in enabled)) for c in contexts],
        sorted((m.name_full, p) for m, p in enabled.items()))).encode()).hexdigest()
    check = (lambda m: material_tree.intact(m, groups)) if verify else material_tree.has_generated
    if (only is None and not stale and scene.get(DIGEST_PROP) == digest
            and all(check(m) for m in enabled if writable(m))):
        if _last_messages[0] == digest:
            report.messages = list(_last_messages[1])  # still true: the panels keep showing them
        return report

    for material in stale:
        if writable(material):
            material_tree.restore(material)
            report.restored += 1
    placed = {name: culling.PlacedLight(light, None) for name, light in lights.items()} if threshold > 0.0 else {}
    gates: dict[str, tuple[str, bpy.types.NodeTree]] = {}  # uid -> (light, its gated group)
    for material, mparams in sorted(enabled.items(), key=lambda item: item[0].name_full):
        if not writable(material):
            what = "is a library override" if material.override_library is not None else "is linked from a library"
            report.messages.append(f"Material {material.name_full!r} {what}: read, not rebuilt")
            continue
        if "fixed_function.enabled" in scene_state.animated_paths(material):
            report.messages.append(f"Material {material.name!r} has Fixed Function keyframed on and off: "
                                   "the tree follows it at sync (sync each frame, as render.py does)")
        uses_by_context = users.get(material, [])
        used: set[str] = set()
        for context, uses in uses_by_context:
            used |= culled_lights(mparams, uses, [lights[n] for n in context.lights], placed, threshold)
        used_lights = [lights[n] for n in sorted(used)]
        gated = {n for n in used if any(n not in c.lights for c, _ in uses_by_context)}
        scenes = sorted({c.scene for c, _ in uses_by_context}, key=lambda s: s.name_full)
        params = _params_for(material, scenes, scene, report)
        key = material_key(mparams, used_lights, params, specialize)
        use_osl = _osl_for(material, scenes, key, sources, gated, report)
        try:
            if (material.get(material_tree.KEY_PROP) != material_tree.build_digest(material, key, sources, gated,
                                                                                   use_osl)
                    or not material_tree.intact(material, groups)):
                material_tree.build(material, key, sources, gated, groups, use_osl)
                report.rebuilt += 1
            values = material_tree.material_values(key, mparams, used_lights, params, material, sources)
            report.values_written += material_tree.write_values(material, values)
        except Exception as error:  # noqa: BLE001 - one material's failure leaves its previous tree
            message = f"Material {material.name!r}: {type(error).__name__}: {error} (previous tree kept)"
            report.error = report.error or message
            report.messages.append(message)
            continue
        sequential = len(key.lights) > SEQUENTIAL_AFTER
        for lk in key.lights:
            if lk.name in gated:
                tree = ensure_light_instance(sources[lk.name], lk, groups, sequential, True)
                gates[tree[UID]] = (lk.name, tree)
    _write_gates(contexts, gates, report)
    report.groups_removed = groups.remove_unused()
    if report.rebuilt or report.restored:
        report.groups_removed += osl.remove_unused_texts()
    if only is None and report.error is None and scene.library is None:  # a failed material is tried again
        scene[DIGEST_PROP] = digest
        _last_messages[:] = [digest, list(report.messages)]
    return report


def _osl_for(material: bpy.types.Material, scenes: list[bpy.types.Scene], key, sources: dict, gated: set[str],
             report: SyncReport) -> bool:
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

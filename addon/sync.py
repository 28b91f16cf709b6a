"""Bring every fixed-function material up to date with what renders.

One node tree is shared data: a material used by several scenes or view
layers holds the union of the lights each of them renders, and a light that
renders in some of them and not in others is *gated* by the rendering view
layer (``nodes.light_instances``).  So a sync reads every view layer that
renders, of every scene (``scene_state.render_contexts``).  What to build
is decided first (``sync_plan``), then applied here; the objects' per-vertex
modifiers are ``vertex_sync``'s.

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
import sys
from dataclasses import dataclass, field

import bpy

from ..core.identity import LightRef
from ..nodes import drivers
from ..nodes import material as material_tree
from ..nodes import texture
from ..nodes import osl, vertex_material
from ..nodes.light_instances import GATES_PROP, ensure_light_instance
from ..nodes.tags import UID, Groups
from . import compat, sync_plan, vertex_sync
from .sync_plan import writable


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


def _sync(scene: bpy.types.Scene, only: bpy.types.Material | None, verify: bool,
          edited: bpy.types.PropertyGroup | None) -> SyncReport:
    report = SyncReport()
    _evaluate(scene, edited)
    if compat.BLENDER_4:  # an enabled material renders its node tree, made where it has none
        for material in [only] if only is not None else bpy.data.materials:
            if material.fixed_function.enabled and writable(material):
                compat.use_nodes(material)
    inputs = sync_plan.gather(scene, only)
    report.messages.extend(inputs.messages)
    enabled, stale = inputs.enabled, inputs.stale
    vertex_objects = sync_plan.vertex_objects(inputs.users, {m: sync_plan.shade_model(m)
                                                             for m in inputs.vertex_enabled}, inputs.affected)
    groups = Groups()
    if not enabled and not stale:
        report.groups_removed = groups.remove_unused() + osl.remove_unused_texts()  # a material deleted
        report.restored += vertex_sync.remove_modifiers(set(), inputs.affected)
        report.groups_removed += Groups(vertex_sync.TREE_TYPE).remove_unused()
        return report
    # Unchanged inputs and intact trees: nothing to do.
    check = (lambda m: material_tree.intact(m, groups)) if verify else material_tree.has_generated
    stored = scene.get(MESSAGES_PROP)
    if (only is None and not stale and scene.get(DIGEST_PROP) == inputs.digest and hasattr(stored, "__len__")
            and all(isinstance(m, str) for m in stored)
            and all(check(m) for m in enabled if writable(m)) and vertex_sync.intact(vertex_objects, verify)):
        report.messages = list(stored)  # still true: said again, as the panels keep showing them
        return report

    decided = sync_plan.plan(inputs, vertex_objects)
    report.messages.extend(decided.messages)
    for material in decided.restore:
        material_tree.restore(material)
        compat.restore_nodes(material)
        report.restored += 1
    gates: dict[str, tuple[LightRef, bpy.types.NodeTree]] = {}  # uid -> (light, its gated group)
    for plan in decided.materials:
        _mark_node_tree_only(plan.material, plan.node_tree_only)
        try:
            _apply(plan, inputs.sources, groups, report)
        except Exception as error:  # noqa: BLE001 - one material's failure leaves its previous tree
            message = f"Material {plan.material.name!r}: {type(error).__name__}: {error} (previous tree kept)"
            report.error = report.error or message
            report.messages.append(message)
            continue
        for lk in plan.gates:
            tree = ensure_light_instance(inputs.sources[lk.name], lk, groups, plan.sequential, True)
            gates[tree[UID]] = (lk.name, tree)
    _write_gates(inputs.contexts, gates, report)
    vertex_groups = Groups(vertex_sync.TREE_TYPE)
    vertex_sync.apply(decided.vertex, vertex_groups, report, inputs.affected, verify)
    report.groups_removed = groups.remove_unused() + vertex_groups.remove_unused()
    if report.rebuilt or report.restored:
        report.groups_removed += osl.remove_unused_texts()
    if only is None and report.error is None and scene.library is None:  # a failed material is tried again
        scene[DIGEST_PROP] = inputs.digest
        stored = scene.get(MESSAGES_PROP)
        if stored is None or list(stored) != report.messages:
            scene[MESSAGES_PROP] = list(report.messages)
    return report


def _apply(plan: sync_plan.MaterialPlan, sources: dict, groups: Groups, report: SyncReport) -> None:
    """Build the material's tree where it was built for something else or
    is damaged, and write its numbers."""
    material = plan.material
    emit = vertex_material.emit_material if plan.per_vertex else None
    texture.remember_links(material)  # what the artist linked into the Texture node, kept for a rebuild
    # (per vertex: the shader key has no lights, its numbers are the fog's alone)
    values = drivers.material_numbers(plan.key, plan.params, plan.lights, plan.scene, material, sources)
    numbers = drivers.digest(values)
    if (material.get(material_tree.KEY_PROP) != material_tree.build_digest(material, plan.key, sources, plan.gated,
                                                                           plan.use_osl)
            or not material_tree.intact(material, groups)):
        report.values_written += material_tree.build(material, plan.program, sources, plan.gated, groups, emit,
                                                     plan.osl_program, values, numbers)
        report.rebuilt += 1
    report.values_written += material_tree.write_values(material, values, numbers)


def _mark_node_tree_only(material: bpy.types.Material, reason: str) -> None:
    """Say on the material why it keeps the node tree where OSL was wanted
    (``osl.NODE_TREE_ONLY``, shown in its panel), or nothing."""
    if reason:
        if material.get(osl.NODE_TREE_ONLY) != reason:
            material[osl.NODE_TREE_ONLY] = reason
    elif osl.NODE_TREE_ONLY in material:
        del material[osl.NODE_TREE_ONLY]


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

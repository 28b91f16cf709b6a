"""Bring every fixed-function material of a scene up to date.

Per material the state key (``core.lighting.material_key``) decides whether
the generated tree is rebuilt; otherwise only numbers that differ are
written, so a second sync changes nothing.  Materials turned off get the
artist's output back.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

from ..core.lighting import material_key
from ..nodes import material as material_tree
from ..nodes.scene_lights import ensure_scene_lights
from . import scene_state


@dataclass
class SyncReport:
    rebuilt: int = 0
    values_written: int = 0
    restored: int = 0
    lights_rebuilt: bool = False

    @property
    def changed(self) -> bool:
        return bool(self.rebuilt or self.values_written or self.restored or self.lights_rebuilt)

    def summary(self) -> str:
        return (f"{self.rebuilt} rebuilt, {self.values_written} values written, "
                f"{self.restored} restored")


_syncing = False


def sync_scene(scene: bpy.types.Scene) -> SyncReport:
    """Sync ``scene``'s materials; re-entrant calls (from update handlers
    fired by the sync itself) return an empty report."""
    global _syncing
    if _syncing:
        return SyncReport()
    _syncing = True
    try:
        return _sync(scene)
    finally:
        _syncing = False


def _sync(scene: bpy.types.Scene) -> SyncReport:
    report = SyncReport()
    params = scene_state.scene_params(scene)
    objects = scene_state.light_objects(scene)
    lights = [scene_state.light_params(o) for o in objects]
    users = scene_state.scene_materials(scene)
    if not any(m.fixed_function.enabled for m in users) and not any(material_tree.has_generated(m) for m in users):
        return report
    lights_tree, report.lights_rebuilt = ensure_scene_lights(scene, lights, {o.name: o for o in objects})
    for material in users:
        if material.node_tree is None:
            continue
        if not material.fixed_function.enabled:
            if material_tree.has_generated(material):
                material_tree.restore(material)
                report.restored += 1
            continue
        mparams = scene_state.material_params(material)
        key = material_key(mparams, lights, params)
        tree = material.node_tree
        if (report.lights_rebuilt or material.get(material_tree.KEY_PROP) != key.digest()
                or not material_tree.has_generated(material)):
            material_tree.remember_artist_output(material)
            material_tree.build(material, key, lights_tree, lights)
            report.rebuilt += 1
        values = material_tree.material_values(key, mparams, lights, params)
        report.values_written += material_tree.write_values(tree, values)
    return report



"""Bring every fixed-function material of a scene up to date.

Per material the state key (``core.lighting.material_key``) decides whether
the generated tree is rebuilt; otherwise only numbers that differ are
written, so a second sync changes nothing.  Materials turned off get the
artist's output back.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy

import numpy as np

from ..core import culling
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


def sync_scene(scene: bpy.types.Scene, only: bpy.types.Material | None = None) -> SyncReport:
    """Sync ``scene``'s materials (or ``only`` that one, if the scene uses
    it); re-entrant calls (from update handlers fired by the sync itself)
    return an empty report."""
    global _syncing
    if _syncing:
        return SyncReport()
    _syncing = True
    try:
        return _sync(scene, only)
    finally:
        _syncing = False


def lights_for(mparams, objects: list[bpy.types.Object], lights: list, scene: bpy.types.Scene) -> list:
    """The lights a material needs: the union, over the objects using it, of
    the lights culling keeps for each (scene order)."""
    threshold = scene.fixed_function.cull_threshold
    if threshold <= 0.0 or not lights:
        return lights
    camera = np.array(scene.camera.matrix_world, float) if scene.camera else None
    kept = set()
    for obj in objects:
        centre, radius = scene_state.bounding_sphere(obj)
        kept.update(light.name for light in culling.kept_lights(mparams, lights, centre, radius, threshold, camera))
    return [light for light in lights if light.name in kept]


def _sync(scene: bpy.types.Scene, only: bpy.types.Material | None) -> SyncReport:
    report = SyncReport()
    users = scene_state.scene_materials(scene)
    if only is not None:
        users = {only: users[only]} if only in users else {}
    if not users:
        return report
    params = scene_state.scene_params(scene)
    objects = scene_state.light_objects(scene)
    lights = [scene_state.light_params(o) for o in objects]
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
        specialize = scene.fixed_function.specialize
        used = lights_for(mparams, users[material], lights, scene) if specialize else lights
        key = material_key(mparams, used, params, specialize)
        tree = material.node_tree
        if (report.lights_rebuilt or material.get(material_tree.KEY_PROP) != key.digest()
                or not material_tree.has_generated(material)):
            material_tree.remember_artist_output(material)
            material_tree.build(material, key, lights_tree, lights)
            report.rebuilt += 1
        values = material_tree.material_values(key, mparams, lights, params)
        report.values_written += material_tree.write_values(tree, values)
    return report



"""Bring every fixed-function material of a scene up to date.

A digest of everything a sync reads lets an unchanged scene return at
once.  Otherwise, per material, the state key (``core.lighting.material_key``)
decides whether the generated tree is rebuilt, and only numbers that differ
are written, so a second sync changes nothing.  Materials turned off get the
artist's output back.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import bpy

from ..core import culling
from ..core.lighting import material_key
from ..nodes import material as material_tree
from . import scene_state


@dataclass
class SyncReport:
    rebuilt: int = 0
    values_written: int = 0
    restored: int = 0

    @property
    def changed(self) -> bool:
        return bool(self.rebuilt or self.values_written or self.restored)

    def summary(self) -> str:
        return (f"{self.rebuilt} rebuilt, {self.values_written} values written, "
                f"{self.restored} restored")


_syncing = False
DIGEST_PROP = "ff_sync_digest"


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
DIGEST_PROP = "ff_sync_digest"


def lights_for(mparams, objects: list[bpy.types.Object], lights: list, placed: list | None,
               threshold: float, spheres: dict) -> list:
    """The lights a material needs: the union, over the objects using it, of
    the lights culling keeps for each (scene order)."""
    if threshold <= 0.0 or not lights:
        return lights
    kept = set()
    for obj in objects:
        centre, radius = spheres[obj]
        kept.update(light.name for light in culling.kept_lights(mparams, placed, centre, radius, threshold))
    return [light for light in lights if light.name in kept]


def _evaluate(scene: bpy.types.Scene) -> None:
    """Bring matrix_world up to date: a script that just moved a light or an
    object has not had the depsgraph evaluate it yet, and culling reads it."""
    context_scene = bpy.context.scene
    layer = bpy.context.view_layer if context_scene == scene else scene.view_layers[0]
    layer.update()


def _sync(scene: bpy.types.Scene, only: bpy.types.Material | None) -> SyncReport:
    report = SyncReport()
    users = scene_state.scene_materials(scene)
    if only is not None:
        users = {only: users[only]} if only in users else {}
    users = {m: objs for m, objs in users.items() if m.node_tree is not None}
    enabled = {m: scene_state.material_params(m) for m in users if m.fixed_function.enabled}
    stale = [m for m in users if m not in enabled and material_tree.has_generated(m)]
    if not enabled and not stale:
        return report
    _evaluate(scene)
    params = scene_state.scene_params(scene)
    objects = scene_state.light_objects(scene)
    lights = [scene_state.light_params(o) for o in objects]
    specialize = scene.fixed_function.specialize
    threshold = scene.fixed_function.cull_threshold if specialize else 0.0
    spheres = {o: scene_state.bounding_sphere(o) for m in enabled for o in users[m]} if threshold > 0.0 else {}

    # Everything the result depends on (camera moves do not matter: they
    # reach the trees through Vector Transform nodes).  Unchanged inputs and
    # intact trees: nothing to do.
    digest = hashlib.sha1(repr((params, specialize, threshold, lights, [
        (m.name, p, [(o.name, spheres.get(o)) for o in users[m]]) for m, p in enabled.items()])).encode()).hexdigest()
    if (only is None and not stale and scene.get(DIGEST_PROP) == digest
            and all(material_tree.has_generated(m) for m in enabled)):
        return report

    for material in stale:
        material_tree.restore(material)
        report.restored += 1
    placed = culling.place(lights, None) if threshold > 0.0 else None
    by_name = {o.name: o for o in objects}
    for material, mparams in enabled.items():
        used = lights_for(mparams, users[material], lights, placed, threshold, spheres)
        key = material_key(mparams, used, params, specialize)
        if material.get(material_tree.KEY_PROP) != key.digest() or not material_tree.has_generated(material):
            material_tree.remember_artist_output(material)
            material_tree.build(material, key, by_name)
            report.rebuilt += 1
        values = material_tree.material_values(key, mparams, lights, params)
        report.values_written += material_tree.write_values(material, values)
    if only is None:
        scene[DIGEST_PROP] = digest
    return report

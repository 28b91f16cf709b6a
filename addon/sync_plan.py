"""What a sync builds, decided before anything is written: the view layers
that render and what each renders (``scene_state``), the enabled and stale
materials, the digest of every input (:func:`gather`: ``Inputs``), then one
value, :class:`SyncPlan` (:func:`plan`): per material its state key, the
lights culling keeps, the lights gated by view layer, the scene settings it
follows and whether it gets the OSL shader (:class:`MaterialPlan`); per
group of objects lit alike per vertex, each material's key and lights
(:class:`VertexGroup`); and the messages.  Nothing here changes the file;
``sync`` applies the plan, ``vertex_sync`` its per-vertex groups.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

import bpy

from ..core import culling
from ..core.expression import FIELDS
from ..core.identity import LightRef
from ..core.lighting import (VERTEX_SHADE_MODELS, LightKey, LightParams, MaterialKey, MaterialParams, SceneParams,
                             ShadeModel, material_key, separate_specular)
from ..core.plan import FRAGMENT, MaterialProgram, chains, material_program
from ..nodes import material as material_tree
from ..nodes import osl
from ..nodes import vertex_lighting, vertex_material
from ..nodes.light_instances import SEQUENTIAL_AFTER
from . import scene_state


def writable(material: bpy.types.Material) -> bool:
    """Whether a sync may change the material (not linked, not an override)."""
    return material.library is None and material.override_library is None


def shade_model(material: bpy.types.Material) -> ShadeModel:
    """The material's shade model, PIXEL for anything not lit per vertex."""
    model = getattr(material.fixed_function, "shade_model", "PIXEL")
    return model if model in VERTEX_SHADE_MODELS else "PIXEL"


def culled_lights(mparams: MaterialParams, uses: list, lights: list[LightParams],
                  placed: dict[LightRef, culling.PlacedLight], threshold: float) -> set[LightRef]:
    """The lights a material needs in one context: the union, over the
    objects using it, of the lights culling keeps for each."""
    if threshold <= 0.0 or not lights or any(use.sphere is None for use in uses):
        return {light.name for light in lights}
    order = [placed[light.name] for light in lights]
    kept: set[LightRef] = set()
    for use in uses:
        centre, radius = use.sphere
        kept.update(light.name for light in culling.kept_lights(mparams, order, centre, radius, threshold))
    return kept


@dataclass
class Inputs:
    """Everything a sync reads, gathered once: the rendering contexts, the
    materials' users in each, which are enabled (with their settings) or
    stale, the lights, and the digest an unchanged file is recognised by."""

    scene: bpy.types.Scene
    contexts: list
    messages: list[str]
    users: dict
    enabled: dict
    stale: list
    shade_models: dict
    #: (one material edited) the objects using it, whose per-vertex modifier
    #: lights all their vertex-lit materials together; None: every object
    affected: set | None
    vertex_enabled: dict
    sources: dict = field(default_factory=dict)
    lights: dict = field(default_factory=dict)
    specialize: bool = True
    threshold: float = 0.0
    digest: str = ""
    #: each scene's parameters as read for this sync (``scene_params_for``)
    scene_reads: dict = field(default_factory=dict)

    @property
    def placed(self) -> dict[LightRef, culling.PlacedLight]:
        """Each light placed for culling (none without a threshold)."""
        if self.threshold <= 0.0:
            return {}
        return {name: culling.PlacedLight(light, None) for name, light in self.lights.items()}


def gather(scene: bpy.types.Scene, only: bpy.types.Material | None) -> Inputs:
    """The sync's inputs for ``scene`` (every scene's rendering view layers),
    or for the material ``only``."""
    contexts = scene_state.render_contexts()
    if not any(c.scene == scene for c in contexts):
        contexts.append(scene_state.gather(scene, scene.view_layers[0]))
    messages: list[str] = []
    for context in contexts:
        messages.extend(p for p in context.problems if p not in messages)
    for each in sorted({c.scene for c in contexts}, key=lambda s: s.name_full):
        messages.extend(scene_state.shaping_limits(each))
    users: dict[bpy.types.Material, list] = {}
    for context in contexts:
        for mat, uses in context.users.items():
            users.setdefault(mat, []).append((context, uses))
    candidates = [only] if only is not None else list(users)
    candidates = [m for m in candidates if m.node_tree is not None]
    enabled = {m: scene_state.material_params(m) for m in candidates if m.fixed_function.enabled}
    stale = [m for m in candidates if m not in enabled and material_tree.has_generated(m)]
    affected: set | None = None
    vertex_enabled = dict(enabled)
    if only is not None:
        affected = {use.obj for _c, uses in users.get(only, ()) for use in uses if use.obj}
        vertex_enabled = {m: scene_state.material_params(m) for m in users
                          if m.fixed_function.enabled and shade_model(m) != "PIXEL" and m.node_tree is not None
                          and any(use.obj in affected for _c, uses in users[m] for use in uses)}
    inputs = Inputs(scene, contexts, messages, users, enabled, stale, {m: shade_model(m) for m in enabled},
                    affected, vertex_enabled)
    if not enabled and not stale:
        return inputs
    inputs.sources = {name: src for c in contexts for name, src in c.lights.items()}
    inputs.lights = {name: scene_state.light_params(src, name) for name, src in inputs.sources.items()}
    inputs.specialize = scene.fixed_function.specialize
    inputs.threshold = scene_state.cull_threshold(scene)
    inputs.digest = _digest(inputs)
    return inputs


def _digest(inputs: Inputs) -> str:
    """Everything the result depends on (camera moves do not matter: they
    reach the trees through Vector Transform nodes)."""
    contexts, enabled = inputs.contexts, inputs.enabled
    with_osl = any(osl.shading_with_osl(c.scene) for c in contexts)
    return hashlib.sha1(repr((inputs.specialize, inputs.threshold, sorted(inputs.lights.items()), [
        (c.scene.name_full, scene_state.scene_params(c.scene), osl.shading_with_osl(c.scene), c.layer.name,
         list(c.lights),
         sorted((m.name_full, [(u.obj.name_full if u.obj else "", u.obj.type if u.obj else "", u.sphere)
                               for u in uses])
                for m, uses in c.users.items() if m in enabled)) for c in contexts],
        sorted((m.name_full, p, inputs.shade_models[m]) for m, p in enabled.items()),
        osl.unavailable() if with_osl else "")).encode()).hexdigest()


def scene_params_for(material: bpy.types.Material, scenes: list[bpy.types.Scene], scene: bpy.types.Scene,
                     messages: list[str], read: dict | None = None) -> SceneParams:
    """The scene settings a material's tree follows: those of ``scene``
    when it uses the material, else of the first scene that does.  A
    number (a global ambient, a fog setting) that differs between them is
    driven per rendering scene; the structural flags cannot be, and are said in ``messages``."""
    read = {} if read is None else read  # each scene's parameters, read once a sync (by ``plan``)

    def params_of(each: bpy.types.Scene) -> SceneParams:
        if each not in read:
            read[each] = scene_state.scene_params(each)
        return read[each]
    chosen = scene if scene in scenes or not scenes else scenes[0]
    params = params_of(chosen)
    others = [params_of(s) for s in scenes if s != chosen]
    flags = ("local_viewer", "two_sided", "clamp", "separate_specular", "fog", "fog_coordinate")
    differing = [f for f in flags for o in others if getattr(o, f) != getattr(params, f)]
    if differing:
        messages.append(f"Material {material.name!r} is shared by scenes whose "
                        f"{', '.join(sorted(set(differing)))} differ: it follows {chosen.name!r}")
    varying = {name for name in FIELDS["scene"] for o in [params, *others]
               if name in o.varying or getattr(o, name) != getattr(params, name)}
    return replace(params, varying=tuple(name for name in FIELDS["scene"] if name in varying))


def scenes_using(inputs: Inputs, material: bpy.types.Material) -> list[bpy.types.Scene]:
    return sorted({c.scene for c, _ in inputs.users.get(material, [])}, key=lambda s: s.name_full)


@dataclass
class MaterialPlan:
    """What one material's tree is built for."""

    material: bpy.types.Material
    params: MaterialParams
    scene: SceneParams
    key: MaterialKey
    #: the lights the tree lights with (per vertex: none, the modifier's)
    lights: list[LightParams]
    #: those of them a view-layer gate multiplies
    gated: set[LightRef]
    per_vertex: bool
    #: why the material keeps the node tree where OSL was wanted ("" if not)
    node_tree_only: str
    #: the program its tree emits (``core.plan.material_program`` of the
    #: key: per vertex, its FRAGMENT stage)
    program: MaterialProgram
    #: the program its OSL shader is written from (with the lights' gates),
    #: None where it gets none
    osl_program: MaterialProgram | None

    @property
    def use_osl(self) -> bool:
        return self.osl_program is not None

    @property
    def sequential(self) -> bool:
        """Its light groups are chained one after another (many lights)."""
        return len(self.key.lights) > SEQUENTIAL_AFTER

    @property
    def gates(self) -> list[LightKey]:
        """The light calls (of ``core.plan.chains``) a view-layer gate multiplies."""
        primary, secondary = chains(self.key)
        return [lk for _slot, lk in primary + secondary if lk.name in self.gated]


def plan_material(inputs: Inputs, material: bpy.types.Material, messages: list[str]) -> MaterialPlan:
    """The key, lights, gates, scene settings and backend of one enabled
    material (messages about it go to ``messages``)."""
    mparams = inputs.enabled[material]
    uses_by_context = inputs.users.get(material, [])
    per_vertex = inputs.shade_models[material] != "PIXEL"
    used: set[LightRef] = set()
    placed = inputs.placed
    for context, uses in uses_by_context if not per_vertex else ():  # (per vertex: the modifier's)
        used |= culled_lights(mparams, uses, [inputs.lights[n] for n in context.lights], placed, inputs.threshold)
    lights = [inputs.lights[n] for n in sorted(used)]
    gated = {n for n in used if any(n not in c.lights for c, _ in uses_by_context)}
    scenes = scenes_using(inputs, material)
    params = scene_params_for(material, scenes, inputs.scene, messages, inputs.scene_reads)
    key = material_key(mparams, lights, params, inputs.specialize)
    if per_vertex:  # lit per vertex: the tree reads the corner colours
        separate = separate_specular(mparams, params)
        key = vertex_material.shader_key(key, inputs.shade_models[material], separate)
        gated = set()
    program = material_program(key, FRAGMENT) if per_vertex else material_program(key)
    shader = (material_program(key, gated=[lk.name in gated or inputs.sources[lk.name].toggles for lk in key.lights])
              if any(osl.shading_with_osl(s) for s in scenes) else None)
    reason = osl_reason(scenes, shader, per_vertex) if shader is not None else ""
    if reason:
        messages.append(f"Material {material.name!r}: {reason}: node tree only")
    use_osl = not reason and any(osl.shading_with_osl(s) for s in scenes)
    return MaterialPlan(material, mparams, params, key, lights, gated, per_vertex, reason, program,
                        shader if use_osl else None)


def osl_reason(scenes: list[bpy.types.Scene], shader: MaterialProgram, per_vertex: bool = False) -> str:
    """Why a material keeps the node tree where some scene using it renders
    with OSL ("" where it gets the OSL shader, or no scene asks for it):
    none may render Cycles without OSL (SVM renders a Script node black),
    the shader (``shader``: the material's program with its lights'
    gates) must fit (``osl.too_big``), and the compiler be there."""
    if not any(osl.shading_with_osl(s) for s in scenes):
        return ""
    if any(s.render.engine == "CYCLES" and not osl.shading_with_osl(s) for s in scenes):
        return "shared by scenes rendering Cycles with and without OSL"
    if per_vertex:
        return "lit per vertex, its tree reads the corners' colours"
    if shader.key.color_material != "NONE" or shader.key.texture != "NONE":
        return "glColor and textures are not in the OSL shader"
    reason = osl.too_big(shader)
    if not reason and osl.unavailable():
        reason = f"the OSL shader cannot be compiled here ({osl.unavailable()})"
    return reason


# --------------------------------------------------------------------------
# Per vertex: the objects' modifiers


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


@dataclass
class VertexGroup:
    """Objects lit alike per vertex (linked duplicates, say): one modifier
    group, with one entry per vertex-lit material (its key and lights for
    these objects)."""

    entries: list[vertex_lighting.Entry]
    objects: list[bpy.types.Object]


@dataclass
class VertexPlan:
    """The per-vertex half of a sync: the groups to build, and the objects
    that keep a modifier (every other one loses its own)."""

    groups: list[VertexGroup] = field(default_factory=list)
    keep: set = field(default_factory=set)


def plan_vertex(objects: dict, inputs: Inputs, vertex_params: dict, messages: list[str]) -> VertexPlan:
    """Each object's vertex-lit materials, each with the lights culling
    keeps for that object alone, grouped by objects lit alike (the
    objects of ``vertex_objects``; ``vertex_params`` the scene settings
    each material follows).  Objects lit by a material with the same lights
    share its numbers (``vertex_lighting.Shared``), and objects lit alike
    share one group, whose numbers a colour edit writes once."""
    enabled, lights, sources = inputs.vertex_enabled, inputs.lights, inputs.sources
    placed, threshold = inputs.placed, inputs.threshold
    result = VertexPlan()
    shared: dict = {}  # objects lit by a material with the same lights: their numbers
    alike: dict[tuple, VertexGroup] = {}
    keys: dict = {}
    by_context: dict = {}
    models = {m: shade_model(m) for m in enabled}
    for obj, need in sorted(objects.items(), key=lambda item: str(item[0])
                            if not isinstance(item[0], bpy.types.Object) else item[0].name_full):
        if not isinstance(obj, bpy.types.Object):
            messages.append(need)
            continue
        if obj.library is not None or obj.override_library is not None:
            messages.append(f"Object {obj.name_full!r} is linked from a library: its per-vertex lighting "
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
                if message not in messages:
                    messages.append(message)
            used: set[LightRef] = set()
            for context, use in context_uses:
                if id(context) not in by_context:
                    by_context[id(context)] = [lights[n] for n in context.lights]
                used |= culled_lights(mparams, [use], by_context[id(context)], placed, threshold)
            names = tuple(sorted(used))
            if (material, names) not in keys:  # objects with the same lights share the key (and its identity)
                keys[material, names] = material_key(mparams, [lights[n] for n in names], params, inputs.specialize)
            key = keys[material, names]
            kept = tuple(lk.name for lk in key.lights)
            by_object = mparams.tracked and mparams.color_source == "OBJECT"
            lit = vertex_lighting.lit_key(key, separate_specular(mparams, params))
            entry = dict(
                material=material, shade_model=models[material], key=key, params=mparams, scene=params,
                lights=tuple(lights[n] for n in kept), sources=tuple(sources[n] for n in kept),
                programs=tuple(material_program(lit, stage, sides=1 + lit.two_sided)
                               for stage in vertex_lighting.stages(lit)),
                attribute=(mparams.color_attribute or default) if mparams.tracked and not by_object else "",
                object_slots=object_slots, slot_count=len(slots), last_slot=last_slot,
                default_attribute=default, colour_object=obj.name_full if by_object else "")
            alike_lights = (material, key, kept)
            if alike_lights not in shared:
                shared[alike_lights] = vertex_lighting.Entry(**entry).share()
            parts.append((id(shared[alike_lights]), entry["attribute"], entry["colour_object"]))
            fields.append(dict(entry, shared=shared[alike_lights]))
        if fields:
            result.keep.add(obj)
            group = (tuple(parts), default, object_slots, len(slots), last_slot)
            if group not in alike:
                alike[group] = VertexGroup([vertex_lighting.Entry(**f) for f in fields], [])
                result.groups.append(alike[group])
            alike[group].objects.append(obj)
    return result


@dataclass
class SyncPlan:
    """Everything a sync changes, decided: the materials whose artist
    output comes back, each enabled material's plan, the per-vertex groups,
    and what the report says about them."""

    restore: list[bpy.types.Material]
    materials: list[MaterialPlan]
    vertex: VertexPlan
    messages: list[str]


def plan(inputs: Inputs, objects: dict) -> SyncPlan:
    """The plan of a sync from its ``inputs`` and the objects lit per
    vertex (``vertex_objects``)."""
    messages: list[str] = []
    materials: list[MaterialPlan] = []
    vertex_params: dict[bpy.types.Material, SceneParams] = {}
    for material in sorted(inputs.enabled, key=lambda m: m.name_full):
        if not writable(material):
            what = "is a library override" if material.override_library is not None else "is linked from a library"
            messages.append(f"Material {material.name_full!r} {what}: read, not rebuilt")
            continue
        messages.extend(scene_state.shaping_limits(material))
        materials.append(plan_material(inputs, material, messages))
        if materials[-1].per_vertex:
            vertex_params[material] = materials[-1].scene
    for material in sorted(inputs.vertex_enabled.keys() - vertex_params.keys(), key=lambda m: m.name_full):
        # lit on an edited material's objects
        vertex_params[material] = scene_params_for(material, scenes_using(inputs, material), inputs.scene, messages,
                                                   inputs.scene_reads)
    vertex = plan_vertex(objects, inputs, vertex_params, messages)
    return SyncPlan([m for m in inputs.stale if writable(m)], materials, vertex, messages)

"""What a sync builds, decided before anything is written: the view layers
that render and what each renders (``scene_state``), the enabled and stale
materials, the digest of every input, and per material its state key, the
lights culling keeps, the lights gated by view layer, the scene settings it
follows and whether it gets the OSL shader.  Nothing here changes the file;
``sync`` applies the plan, ``vertex_sync`` lights the objects' corners.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace

import bpy

from ..core import culling
from ..core.expression import FIELDS
from ..core.lighting import LightParams, MaterialKey, MaterialParams, SceneParams, material_key, separate_specular
from ..nodes import material as material_tree
from ..nodes import osl
from ..nodes import vertex_material
from . import scene_state


def writable(material: bpy.types.Material) -> bool:
    """Whether a sync may change the material (not linked, not an override)."""
    return material.library is None and material.override_library is None


def shade_model(material: bpy.types.Material) -> str:
    """The material's shade model, PIXEL for anything not lit per vertex."""
    model = getattr(material.fixed_function, "shade_model", "PIXEL")
    return model if model in vertex_material.VERTEX_MODELS else "PIXEL"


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

    @property
    def placed(self) -> dict[str, culling.PlacedLight]:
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
                     messages: list[str]) -> SceneParams:
    """The scene settings a material's tree follows: those of ``scene``
    when it uses the material, else of the first scene that does.  A
    number (a global ambient, a fog setting) that differs between them is
    driven per rendering scene; the structural flags cannot be, and are said in ``messages``."""
    chosen = scene if scene in scenes or not scenes else scenes[0]
    params = scene_state.scene_params(chosen)
    others = [scene_state.scene_params(s) for s in scenes if s != chosen]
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
    gated: set[str]
    per_vertex: bool
    #: why the material keeps the node tree where OSL was wanted ("" if not)
    node_tree_only: str
    use_osl: bool


def plan_material(inputs: Inputs, material: bpy.types.Material, messages: list[str]) -> MaterialPlan:
    """The key, lights, gates, scene settings and backend of one enabled
    material (messages about it go to ``messages``)."""
    mparams = inputs.enabled[material]
    uses_by_context = inputs.users.get(material, [])
    per_vertex = inputs.shade_models[material] != "PIXEL"
    used: set[str] = set()
    placed = inputs.placed
    for context, uses in uses_by_context if not per_vertex else ():  # (per vertex: the modifier's)
        used |= culled_lights(mparams, uses, [inputs.lights[n] for n in context.lights], placed, inputs.threshold)
    lights = [inputs.lights[n] for n in sorted(used)]
    gated = {n for n in used if any(n not in c.lights for c, _ in uses_by_context)}
    scenes = scenes_using(inputs, material)
    params = scene_params_for(material, scenes, inputs.scene, messages)
    key = material_key(mparams, lights, params, inputs.specialize)
    if per_vertex:  # lit per vertex: the tree reads the corner colours
        separate = separate_specular(mparams, params)
        key = vertex_material.shader_key(key, inputs.shade_models[material], separate)
        gated = set()
    reason = osl_reason(scenes, key, inputs.sources, gated, per_vertex)
    if reason:
        messages.append(f"Material {material.name!r}: {reason}: node tree only")
    use_osl = not reason and any(osl.shading_with_osl(s) for s in scenes)
    return MaterialPlan(material, mparams, params, key, lights, gated, per_vertex, reason, use_osl)


def osl_reason(scenes: list[bpy.types.Scene], key: MaterialKey, sources: dict, gated: set[str],
               per_vertex: bool = False) -> str:
    """Why a material keeps the node tree where some scene using it renders
    with OSL ("" where it gets the OSL shader, or no scene asks for it):
    none may render Cycles without OSL (SVM renders a Script node black),
    the shader must fit (``osl.too_big``), and the compiler be there."""
    if not any(osl.shading_with_osl(s) for s in scenes):
        return ""
    if any(s.render.engine == "CYCLES" and not osl.shading_with_osl(s) for s in scenes):
        return "shared by scenes rendering Cycles with and without OSL"
    if per_vertex:
        return "lit per vertex, its tree reads the corners' colours"
    if key.color_material != "NONE" or key.texture != "NONE":
        return "glColor and textures are not in the OSL shader"
    reason = osl.too_big(key, [lk.name in gated or sources[lk.name].toggles for lk in key.lights])
    if not reason and osl.unavailable():
        reason = f"the OSL shader cannot be compiled here ({osl.unavailable()})"
    return reason

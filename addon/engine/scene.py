"""What a frame draws, read from the evaluated depsgraph each frame.

The depsgraph a render (or the viewport) evaluates already follows the
view layer's rules: collections excluded or hidden from render, objects
hidden, modifiers shown for render, instances of collections and Geometry
Nodes, animation at this frame.  Its object instances are what is drawn
and its lights what lights it (each placed by its instance matrix); the
numbers come from ``scene_state``'s adapters, read from the evaluated
datablocks, so keyframes and drivers are followed with no sync.

Each material becomes a :class:`MaterialDraw`: its parameters, its state
key (``core.lighting.material_key``, every rendering light, no culling:
the image is exact), the draw key of its program, the stream it draws
from and its texture.  A material without fixed-function lighting, or a
slot with none, draws as GL's default material with the material's
Viewport Display colour as the diffuse colour.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import bpy
import numpy as np

from ...core.lighting import LightParams, MaterialKey, MaterialParams, SceneParams, material_key, separate_specular
from ...core.raster import DrawKey, fitting_lights
from ...nodes.light_instances import LightSource
from .. import scene_state
from .meshes import StreamSpec, geometry_key
from .textures import TextureSource, texture_source

DEFAULT = "default"
#: Blend Layers' default: the nearest blended surfaces a pixel draws.
DEFAULT_BLEND_LAYERS = 8


@dataclass
class MaterialDraw:
    """One material as the engine draws it this frame."""

    name: str
    params: MaterialParams
    key: MaterialKey  # the state key, with the lights' identities (the numbers' slots)
    draw_key: DrawKey
    spec: StreamSpec
    texture: TextureSource | None = None


@dataclass
class ObjectDraw:
    """One drawn instance: its mesh, world matrix, colour (glColor for an
    OBJECT colour source) and the material of each slot."""

    geometry: tuple
    mesh: bpy.types.Mesh
    matrix: np.ndarray
    colour: tuple
    slots: list[MaterialDraw]
    flagged: bool
    holdout: bool = False  # drawn transparent black, hiding what is behind (Cycles' holdout)


@dataclass
class Frame:
    """A frame's drawing: lights, materials, objects, the viewer-independent
    settings, and one line per problem for the report."""

    scene: SceneParams
    lights: list[LightParams]
    materials: dict[str, MaterialDraw]
    objects: list[ObjectDraw]
    background: tuple
    problems: list[str] = field(default_factory=list)
    changed_ids: set = field(default_factory=set)
    #: the most blended layers a pixel draws (the engine's Blend Layers)
    blend_layers: int = DEFAULT_BLEND_LAYERS


def updated_ids(depsgraph: bpy.types.Depsgraph) -> tuple[set, set]:
    """(geometry, any) changes the depsgraph reports, as (type, name) of
    the original datablocks."""
    geometry, anything = set(), set()
    for update in depsgraph.updates:
        original = update.id.original
        name = (type(original).__name__, original.name_full)
        anything.add(name)
        if update.is_updated_geometry:
            geometry.add(name)
    return geometry, anything


def read_frame(depsgraph: bpy.types.Depsgraph, geometry_changed: set | None, changed: set | None,
               shown=None) -> Frame:
    """Everything the depsgraph draws, with ``geometry_changed`` the
    (type, name) of datablocks whose geometry may have changed (None:
    every one) and ``changed`` of any that changed (images); ``shown``,
    where given, the instances drawn and lighting (a viewport's local
    view)."""
    scene = depsgraph.scene
    params = scene_state.scene_params(scene)
    problems: list[str] = []
    receivers: dict[str, Receivers] = {}
    lights = _lights(depsgraph, problems, receivers, shown)
    world = scene.world
    background = (0.0, 0.0, 0.0, 0.0) if scene.render.film_transparent else \
        (*(_finite(c) for c in (world.color if world is not None else (0.0, 0.0, 0.0))), 1.0)
    settings = getattr(scene, "fixed_function_render", None)
    layers = int(settings.blend_layers) if settings is not None else DEFAULT_BLEND_LAYERS
    frame = Frame(params, lights, {}, [], background, problems, changed if changed is not None else set(), layers)
    problems.extend(not_drawn(scene))
    specialize = scene.fixed_function.specialize
    camera_rays = _CameraRays(depsgraph)
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type not in scene_state.SURFACE_TYPES or shown is not None and not shown(inst):
            continue
        seen = camera_rays.seen(inst)
        if seen is None:
            continue
        matrix = np.array(inst.matrix_world, float)
        if not np.isfinite(matrix).all():
            problems.append(f"Object {obj.original.name!r} has a non-finite transform: left out")
            continue
        if not inst.is_instance and inst.show_particles:
            problems.extend(_hair(obj))
        catcher = obj if obj.is_shadow_catcher else inst.parent if inst.is_instance and inst.parent is not None \
            and inst.parent.is_shadow_catcher else None  # Cycles: the object's setting or its instancer's
        if catcher is not None:
            problems.append(f"Object {catcher.original.name!r} is a shadow catcher: not drawn as one, it is lit as "
                            "any object")
        if not inst.show_self:  # an instancer or emitter that does not show itself in renders
            continue
        mesh = obj.data if obj.type == "MESH" else _converted(obj)
        if mesh is None:
            if obj.type != "VOLUME":
                problems.append(f"Object {obj.original.name!r} ({obj.type.title()}) has no mesh to draw: left out")
            continue
        lit = _lit(lights, receivers, obj.original) if receivers else lights
        held = seen == HOLDOUT
        slots = [_material(frame, slot.material, mesh, lit, params, specialize, held)
                 for slot in obj.material_slots] or [_material(frame, None, mesh, lit, params, specialize)]
        key = geometry_key(obj, mesh)
        flagged = geometry_changed is None or ("Object", obj.original.name_full) in geometry_changed or \
            ("Mesh", getattr(getattr(mesh, "original", None), "name_full", "")) in geometry_changed
        colour = tuple(_finite(c, 1.0) for c in obj.color[:3])
        frame.objects.append(ObjectDraw(key, mesh, matrix, colour, slots, flagged, holdout=held))
    problems[:] = dict.fromkeys(problems)  # an instanced object's line once
    return frame


HOLDOUT, DRAWN = "holdout", "drawn"


class _CameraRays:
    """What camera rays see of an instance, as Cycles decides it
    (``blender/object.cpp``, ``sync_object``): nothing where the object,
    or the instancer it comes from, has Visibility > Camera off, or where
    the instancer is in an Indirect Only collection; a holdout where the
    instancer is one (Object > Visibility > Holdout) or is in a Holdout
    collection.  Each instancer is asked once per frame."""

    def __init__(self, depsgraph: bpy.types.Depsgraph):
        self.layer = depsgraph.view_layer_eval
        self.flags: dict[int, tuple[bool, bool]] = {}

    def seen(self, inst: bpy.types.DepsgraphObjectInstance) -> str | None:
        """HOLDOUT, DRAWN, or None where camera rays do not see it."""
        obj = inst.object
        parent = inst.parent if inst.is_instance and inst.parent is not None else obj
        if not obj.visible_camera or not parent.visible_camera:
            return None
        pointer = parent.as_pointer()
        flags = self.flags.get(pointer)
        if flags is None:
            flags = self.flags[pointer] = (parent.holdout_get(view_layer=self.layer),
                                           parent.indirect_only_get(view_layer=self.layer))
        holdout, indirect_only = flags
        if holdout:
            return HOLDOUT
        return None if indirect_only else DRAWN


def not_drawn(scene: bpy.types.Scene) -> list[str]:
    """The scene's settings the engine does not draw: one line each (motion
    blur and depth of field are drawn through several samples, not one)."""
    lines = []
    settings = getattr(scene, "fixed_function_render", None)
    one_sample = settings is None or settings.samples < 2
    if scene.render.use_motion_blur and one_sample:
        lines.append("Motion blur: one sample draws the frame's instant, nothing blurred (raise Samples to "
                     "draw it)")
    camera = scene.camera
    if camera is not None and camera.type == "CAMERA" and camera.data.dof.use_dof and one_sample:
        lines.append(f"Camera {camera.name!r} has depth of field: one sample sees through the lens's centre, "
                     "everything in focus (raise Samples to draw it)")
    return lines


def _hair(obj: bpy.types.Object) -> list[str]:
    """A line per hair particle system the render shows as strands (hair
    shown as objects or collections is drawn: those are instances)."""
    return [f"Object {obj.original.name!r} has hair (particle system {modifier.particle_system.name!r}): not drawn"
            for modifier in obj.modifiers if modifier.type == "PARTICLE_SYSTEM" and modifier.show_render
            and modifier.particle_system.settings.type == "HAIR"
            and modifier.particle_system.settings.render_type == "PATH"]


def _finite(value: float, default: float = 0.0) -> float:
    value = float(value)
    return value if math.isfinite(value) else default


def _converted(obj: bpy.types.Object) -> bpy.types.Mesh | None:
    """A curve, surface, text or metaball's evaluated mesh (None where it
    makes none)."""
    try:
        mesh = obj.to_mesh()
    except RuntimeError:
        return None
    return mesh if mesh is not None and len(mesh.polygons) else None


@dataclass
class Receivers:
    """A light's receiver collection (light linking) as Blender's light sets
    read it (``depsgraph_light_linking.cc``): each object's state,
    INCLUDE or EXCLUDE (an object of a child collection, at any depth, the
    child's; the last one listed where it is reached twice).  A light
    whose collection includes any object lights only those it includes,
    else every object it does not exclude."""

    states: dict[int, str]  # an original object's pointer -> its state
    includes: bool

    @staticmethod
    def of(collection: bpy.types.Collection) -> "Receivers":
        states: dict[int, str] = {}
        for child, entry in zip(collection.children, collection.collection_children):
            for obj in child.all_objects:
                states[obj.as_pointer()] = entry.light_linking.link_state
        for obj, entry in zip(collection.objects, collection.collection_objects):
            states[obj.as_pointer()] = entry.light_linking.link_state
        return Receivers(states, "INCLUDE" in states.values())

    def lights(self, obj: bpy.types.Object) -> bool:
        state = self.states.get(obj.as_pointer())
        return state == "INCLUDE" if self.includes else state != "EXCLUDE"


def _lit(lights: list[LightParams], receivers: dict[str, "Receivers"], obj: bpy.types.Object) -> list[LightParams]:
    """The lights that light ``obj`` (an original), after light linking."""
    return [light for light in lights if light.name not in receivers or receivers[light.name].lights(obj)]


def _lights(depsgraph: bpy.types.Depsgraph, problems: list[str],
            receivers: dict[str, Receivers] | None = None, shown=None) -> list[LightParams]:
    """Every light the depsgraph renders, placed by its instance matrix,
    sorted by identity (as ``scene_state.gather`` sorts them); into
    ``receivers``, by light, those with a receiver collection."""
    found: dict[str, LightParams] = {}
    for inst in depsgraph.object_instances:
        obj = inst.object
        if obj.type != "LIGHT" or shown is not None and not shown(inst):
            continue
        matrix = tuple(tuple(float(v) for v in row) for row in inst.matrix_world)
        if not all(math.isfinite(v) for row in matrix for v in row):
            problems.append(f"Light {obj.original.name!r} has a non-finite transform: left out")
            continue
        name = obj.original.name_full
        linking = getattr(obj.original, "light_linking", None)
        if linking is not None and linking.blocker_collection is not None:
            problems.append(f"Light {obj.original.name!r} has a blocker collection (shadow linking): not drawn, "
                            "the engine casts no shadows")
        if inst.is_instance:
            parent = inst.parent.original.name_full if inst.parent is not None else ""
            name = f"{name} @ {parent} #{','.join(str(i) for i in inst.persistent_id)}"
        if linking is not None and linking.receiver_collection is not None and receivers is not None:
            receivers[name] = Receivers.of(linking.receiver_collection)
        found[name] = scene_state.light_params(LightSource(obj, matrix=matrix), name)
    return [found[name] for name in sorted(found)]


def _material(frame: Frame, material: bpy.types.Material | None, mesh, lights: list[LightParams],
              scene: SceneParams, specialize: bool, holdout: bool = False) -> MaterialDraw:
    """The material as the engine draws it (one entry per name: a material
    lit by fewer lights through light linking, or on a holdout, which
    draws it unblended, is an entry of its own)."""
    original = material.original if material is not None else None
    enabled = material is not None and material.fixed_function.enabled
    if original is not None and enabled:
        name = original.name_full
    else:
        colour = tuple(_finite(c, 0.8) for c in (material.diffuse_color[:3] if material is not None else (0.8,) * 3))
        name = f"{DEFAULT}:{colour}"
    if len(lights) < len(frame.lights):  # light linking: this material as lit by fewer lights
        name += f" | lit by {', '.join(light.name for light in lights)}"
    holdout = holdout and material is not None and enabled and material.fixed_function.blend != "OPAQUE"
    if holdout:
        name += " | holdout"
    if name in frame.materials:
        return frame.materials[name]
    if material is not None and enabled:
        params = scene_state.material_params(material)
        shading = material.fixed_function.shade_model
    else:
        red, green, blue = (max(c, 0.0) for c in colour)
        params = MaterialParams(name=name, diffuse=(red, green, blue))
        shading = "PIXEL"
    key = material_key(params, lights, scene, specialize)
    separate = shading != "PIXEL" and separate_specular(params, scene)
    held = fitting_lights(key, shading, separate)
    if held < len(key.lights):
        frame.problems.append(f"Material {params.name!r} is lit by {len(key.lights)} lights, one program holds "
                              f"{held}: the {len(key.lights) - held} after {key.lights[held - 1].name!r} are left "
                              "out" if held else f"Material {params.name!r}: not even one light fits: drawn unlit")
        key = replace(key, lights=key.lights[:held])
    if holdout:  # a holdout hides what is behind it, whatever its material's blend
        key = replace(key, blend="OPAQUE")
    texture = None
    if key.texture != "NONE" and original is not None:
        texture, problem = texture_source(original)
        if problem is not None:
            frame.problems.append(f"Material {original.name!r}: {problem}: drawn untextured (Texture Color white)")
    draw_key = DrawKey.of(key, shading, separate, texture.key if texture is not None else None)
    colour_name = params.color_attribute if draw_key.colour == "ATTRIBUTE" else None
    spec = StreamSpec(shading, colour_name, texture.coordinates if texture is not None else None)
    lit = replace(key, separate_specular=separate) if shading != "PIXEL" else key
    entry = frame.materials[name] = MaterialDraw(name, params, lit, draw_key, spec, texture)
    return entry

"""Read Blender scenes into the plain parameters of ``core.lighting``.

This is the one place that knows how Blender's data maps to GL state; the
sync and the oracle adapter both start from what it returns.

*Render contexts.*  A light adds light exactly where Blender renders it:
per view layer, not in a collection excluded from it, not under a
collection (at any depth) hidden from render, not hidden from render
itself.  Collection instances are followed (their lights and meshes,
placed by the instancer); what only evaluation makes (Geometry Nodes
instances and Set Material, instancing on vertices or faces) is read from
the view layer's evaluated depsgraph, for objects that render.

Non-finite numbers (NaN, Inf set through the Python API) are replaced here
by the property's default, so they never reach a node tree.
"""

from __future__ import annotations

import contextlib
import math
from dataclasses import dataclass, field
from typing import Iterable, Sequence

import bpy
from mathutils import Matrix, Vector

from ..core import culling
from ..core.expression import FIELDS, FieldOwner, field_props, properties_function
from ..core.identity import LightId, LightSource
from ..core.lighting import MATERIAL_CHANNELS, LightKind, LightParams, MaterialParams, SceneParams, finite
from ..core.sockets import S
from ..nodes.drivers import animated_paths
from ..nodes.texture import records, texture_node
from ..nodes.vertex_lighting import is_generated_group

#: Blender's light types as GL lights (an area light as a point).
KINDS: dict[str, LightKind] = {"SUN": "DIRECTIONAL", "POINT": "POINT", "AREA": "POINT", "SPOT": "SPOT"}
SURFACE_TYPES = {"MESH", "CURVE", "SURFACE", "META", "FONT", "CURVES", "POINTCLOUD", "VOLUME"}
#: Modifiers whose result cannot change over time by themselves: an object
#: with only these (and no animation) keeps its bounds, so culling holds on
#: every frame.
STATIC_MODIFIERS = {"SUBSURF", "MIRROR", "BEVEL", "SOLIDIFY", "TRIANGULATE", "WEIGHTED_NORMAL", "EDGE_SPLIT",
                    "DECIMATE", "REMESH", "SMOOTH", "MULTIRES", "WELD", "WIREFRAME", "SKIN", "SCREW"}
MAX_INSTANCE_DEPTH = 8


def _fields(owner: FieldOwner, ids: dict[str, object], names: Sequence[str] | None = None) -> dict:
    """The numeric fields of ``owner`` (``core.expression.FIELDS``: those
    ``names``), each read from Blender's properties of ``ids`` by owner."""
    return properties_function(owner, tuple(FIELDS[owner] if names is None else names))(**ids)


# --------------------------------------------------------------------------
# Animation: which inputs can change over the frame range


def _any_prefix(paths: Iterable[str], prefixes: Sequence[str]) -> bool:
    return any(p.startswith(prefix) for p in paths for prefix in prefixes)


def transform_animated(obj: bpy.types.Object) -> bool:
    """Whether the object's placement can change over time: animation,
    drivers or constraints on it or any parent."""
    while obj is not None:
        if obj.constraints or animated_paths(obj):
            return True
        obj = obj.parent
    return False


def shape_animated(obj: bpy.types.Object) -> bool:
    """Whether the object's bounds can change over time besides its
    transform (deforming or time-dependent modifiers, animated shapes)."""
    if any(m.type not in STATIC_MODIFIERS and not (m.type == "NODES" and is_generated_group(m.node_group))
           for m in getattr(obj, "modifiers", ())):
        return True  # the generated per-vertex lighting changes no bounds
    data = obj.data
    keys = getattr(data, "shape_keys", None)
    return bool(animated_paths(data) or (keys is not None and animated_paths(keys)))


#: Which fields of a light each of its animation channels
#: (``core.lighting.LIGHT_CHANNELS``) follows: a keyframe on a property one
#: of them reads (``core.expression.FIELDS``) animates the channel.
LIGHT_CHANNEL_FIELDS = {"ambient": ("ambient",), "diffuse": ("diffuse",), "specular": ("specular",),
                        "attenuation": ("constant_attenuation", "linear_attenuation", "quadratic_attenuation"),
                        "spot": ("spot_cutoff", "spot_exponent")}
#: The light data's paths each channel follows (its ray visibility, on the
#: object, is read at sync: ``light_limits``).
LIGHT_PATHS = {channel: tuple(dict.fromkeys(p.path for name in names for p in field_props("light", name)
                                            if p.owner == "light"))
               for channel, names in LIGHT_CHANNEL_FIELDS.items()}


def light_animation(source: LightSource) -> tuple[str, ...]:
    paths = animated_paths(source.obj.data)
    channels = [c for c, prefixes in LIGHT_PATHS.items() if _any_prefix(paths, prefixes)]
    if any(transform_animated(o) for o in (source.obj, *source.chain)):
        channels.append("transform")
    if source.toggles:
        channels.append("visibility")
    return tuple(channels)


#: Settings that shape a tree (which nodes exist), not numbers in it: a
#: keyframe on one is followed at sync only.
MATERIAL_SHAPING = ("enabled", "model", "shade_model", "color_material", "color_source", "texture_mode",
                    "alpha_test", "blend")
SCENE_SHAPING = ("local_viewer", "two_sided", "clamp", "separate_specular", "specialize", "fog_mode",
                 "fog_coordinate")


def shaping_limits(owner: bpy.types.ID) -> list[str]:
    """The keyframed settings of a material or scene that shape its trees:
    one line each, for the report."""
    names = MATERIAL_SHAPING if isinstance(owner, bpy.types.Material) else SCENE_SHAPING
    paths = animated_paths(owner)
    keyed = [name for name in names if f"fixed_function.{name}" in paths]
    if not keyed:
        return []
    kind = "Material" if isinstance(owner, bpy.types.Material) else "Scene"
    return [f"{kind} {owner.name!r} has {', '.join(keyed)} keyframed: the tree follows "
            f"{'it' if len(keyed) == 1 else 'them'} at sync (sync each frame, as render.py does)"]


def light_limits(obj: bpy.types.Object) -> list[str]:
    """What a light does that the lighting cannot follow without a sync per
    frame, or at all: one line each, for the report."""
    problems = []
    if _any_prefix(animated_paths(obj.data), ("type",)):
        problems.append(f"Light {obj.name!r} has its type animated: the lighting follows the type at sync "
                        "(sync each frame, as render.py does)")
    if _any_prefix(animated_paths(obj), ("visible_diffuse", "visible_glossy")):
        problems.append(f"Light {obj.name!r} has its ray visibility animated: the lighting follows it at sync "
                        "(sync each frame, as render.py does)")
    linking = getattr(obj, "light_linking", None)
    if linking is not None and (linking.receiver_collection is not None or linking.blocker_collection is not None):
        problems.append(f"Light {obj.name!r} uses light linking, which fixed-function lighting does not follow: "
                        "it lights every object")
    return problems


def material_animation(material: bpy.types.Material) -> tuple[str, ...]:
    """The material's animated channels: those whose field reads a keyframed property."""
    paths = animated_paths(material)
    if not paths:
        return ()
    return tuple(c for c in MATERIAL_CHANNELS if _any_prefix(paths, [p.path for p in field_props("material", c)]))


# --------------------------------------------------------------------------
# Parameters


def varying_fields(scene: bpy.types.Scene) -> tuple[str, ...]:
    """The scene's numeric fields that a keyframe or driver changes."""
    paths = animated_paths(scene)
    if not paths:
        return ()
    return tuple(name for name in FIELDS["scene"] if any(p.path in paths for p in field_props("scene", name)))


def scene_params(scene: bpy.types.Scene) -> SceneParams:
    ff = scene.fixed_function
    return SceneParams(local_viewer=ff.local_viewer, two_sided=ff.two_sided, clamp=ff.clamp,
                       separate_specular=ff.separate_specular, fog_mode=ff.fog_mode,
                       fog_coordinate=ff.fog_coordinate, varying=varying_fields(scene),
                       **_fields("scene", {"scene": scene}))


def cull_threshold(scene: bpy.types.Scene) -> float:
    """The scene's threshold, NaN or Inf read as the default; 0 without
    specialization."""
    ff = scene.fixed_function
    if not ff.specialize:
        return 0.0
    value = finite(ff.cull_threshold, culling.DEFAULT_THRESHOLD)
    return min(max(value, 0.0), 1.0)


def material_params(material: bpy.types.Material) -> MaterialParams:
    ff = material.fixed_function
    return MaterialParams(name=material.name_full, model=ff.model, animated=material_animation(material),
                          color_material=ff.color_material, color_source=ff.color_source,
                          color_attribute=ff.color_attribute, texture_mode=ff.texture_mode,
                          alpha_test=ff.alpha_test, blend=ff.blend, **_fields("material", {"material": material}))


#: The fields only a spot has (every other light's: GL's defaults).
SPOT_FIELDS = ("spot_cutoff", "spot_exponent")


def light_id(obj: bpy.types.Object, via: Sequence[bpy.types.Object] = (),
             persistent_id: Sequence[int] = ()) -> LightId:
    """The one identity of a light (``obj``, an original object) wherever it
    is read, the sync's walk or the render engine's depsgraph: reached
    through the instancers ``via`` (a collection instance's, outermost
    first, or the object evaluation instances it from), with
    ``persistent_id`` its id in the depsgraph where only evaluation makes
    it.  The objects are known by their session ids (``ID.session_uid``),
    never reused while Blender runs, where a freed object's pointer is: a
    light added after one was deleted is another light, also to the
    programs and numbers cached by key."""
    where = " / ".join(o.name_full for o in via)
    if persistent_id:
        where += f" #{','.join(str(i) for i in persistent_id)}"
    return LightId(obj.session_uid, tuple(o.session_uid for o in via), tuple(persistent_id), obj.name_full,
                   where.strip())


def light_params(source: LightSource, name: LightId) -> LightParams:
    light = source.obj.data
    kind = KINDS.get(light.type, "POINT")
    matrix = source.matrix if source.matrix is not None else tuple(tuple(row) for row in world_matrix(source))
    # without diffuse rays a light lights no diffuse (nor ambient) term, without glossy rays no highlight
    diffuse_rays, glossy_rays = source.obj.visible_diffuse, source.obj.visible_glossy
    names = [n for n in FIELDS["light"] if kind == "SPOT" or n not in SPOT_FIELDS]
    return LightParams(
        name=name, kind=kind, space=light.fixed_function.space, matrix=matrix,
        animated=tuple(c for c in light_animation(source)
                       if (diffuse_rays or c not in ("ambient", "diffuse")) and (glossy_rays or c != "specular")),
        **_fields("light", {"light": light, "visibility": source.obj}, names))


def world_matrix(source: LightSource) -> Matrix:
    """A light's world matrix: its own, placed by its collection instancers."""
    world = source.obj.matrix_world.copy()
    for instancer in reversed(source.chain):
        world = instancer.matrix_world @ Matrix.Translation(-instancer.instance_collection.instance_offset) @ world
    return world


def texture_feeds(material: bpy.types.Material) -> dict[str, tuple[bpy.types.Node, str]]:
    """What the material's texture environment reads: texture input -> (the
    artist's node, its output identifier), the generated Texture node's live
    links, else what the sync remembered on the artist's nodes (where no
    sync has built the node)."""
    tree = material.node_tree
    if tree is None:
        return {}
    generated = texture_node(tree)
    if generated is not None and any(name in generated.inputs for name in (S.TEXTURE_COLOR, S.TEXTURE_ALPHA)):
        found = {}
        for name in (S.TEXTURE_COLOR, S.TEXTURE_ALPHA):
            socket = generated.inputs.get(name)
            link = next((l for l in socket.links if not l.is_muted), None) if socket is not None else None
            if link is not None:
                found[name] = through_reroutes(link)
        return found
    found = {}
    for node in sorted(tree.nodes, key=lambda n: n.name):
        for name, record in records(node, material).items():
            if not record.get("muted", 0) and name not in found:
                found[name] = (node, record.get("output"))
    return found


def through_reroutes(link: bpy.types.NodeLink) -> tuple[bpy.types.Node, str]:
    """The node and output identifier a link comes from, past reroutes."""
    node, socket = link.from_node, link.from_socket
    for _ in range(64):
        if node.bl_idname != "NodeReroute" or not node.inputs[0].links:
            break
        upstream = node.inputs[0].links[0]
        node, socket = upstream.from_node, upstream.from_socket
    return node, socket.identifier


def bounding_sphere(obj: bpy.types.Object) -> tuple[tuple[float, float, float], float] | None:
    """World-space centre and radius enclosing the object's bounding box;
    None where it is not finite."""
    m = obj.matrix_world
    corners = [m @ Vector(c) for c in obj.bound_box]
    centre = sum(corners, Vector()) / len(corners)
    radius = max((c - centre).length for c in corners)
    if not (all(math.isfinite(x) for x in centre) and math.isfinite(radius)):
        return None
    return tuple(centre), radius


def light_placed(obj: bpy.types.Object, matrix, problems: list[str]) -> bool:
    """Whether the light ``obj`` (an original) adds light where ``matrix``
    (its world matrix) places it, as the sync's walk, its evaluated
    instances and the engine's depsgraph all decide it: only with a finite
    transform; else one line in ``problems``, and it is left out."""
    if all(math.isfinite(x) for row in matrix for x in row):
        return True
    problems.append(f"Light {obj.name!r} has a non-finite transform: left out")
    return False


# --------------------------------------------------------------------------
# What renders


@dataclass
class Use:
    """One object using a material in a context; ``sphere`` bounds it on
    every frame, or is None where it cannot (instanced, moving, deforming):
    then no light is culled for it."""

    obj: bpy.types.Object | None
    sphere: tuple | None


@dataclass
class RenderContext:
    """What one view layer of one scene renders."""

    scene: bpy.types.Scene
    layer: bpy.types.ViewLayer
    lights: dict[LightId, LightSource] = field(default_factory=dict)  # sorted at the end
    users: dict[bpy.types.Material, list[Use]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    visible: set[int] = field(default_factory=set)  # pointers of objects rendering in their own right
    instanced: set[tuple[int, int]] = field(default_factory=set)  # (top instancer, object) pointers

    def renders(self, obj: bpy.types.Object, instancer: bpy.types.Object | None = None) -> bool:
        """Whether ``obj`` (an original object, placed by the top-level
        ``instancer`` if it is an instance) renders in this context."""
        if instancer is None:
            return obj.as_pointer() in self.visible
        if instancer.instance_type == "COLLECTION":
            return (instancer.as_pointer(), obj.as_pointer()) in self.instanced
        return instancer.as_pointer() in self.visible


def render_contexts(scenes: Iterable[bpy.types.Scene] | None = None) -> list[RenderContext]:
    """Every view layer that renders (and the one on screen), of every scene."""
    window_layer = getattr(bpy.context, "view_layer", None)
    contexts = []
    for scene in (bpy.data.scenes if scenes is None else scenes):
        for layer in scene.view_layers:
            if layer.use or layer == window_layer:
                contexts.append(gather(scene, layer))
    return contexts


def gather(scene: bpy.types.Scene, layer: bpy.types.ViewLayer) -> RenderContext:
    context = RenderContext(scene, layer)
    walker = _Walker(context)
    walker.layer_collection(layer.layer_collection)
    if walker.evaluated:
        with _as_rendered(walker.evaluated, layer):
            _evaluated_instances(context)
    context.lights = dict(sorted(context.lights.items()))
    return context


class _Walker:
    def __init__(self, context: RenderContext):
        self.context = context
        self.seen: set[tuple] = set()
        self.evaluated: list[bpy.types.Object] = []  # rendering objects whose result only evaluation knows

    def layer_collection(self, lc: bpy.types.LayerCollection) -> None:
        if lc.exclude or lc.collection.hide_render:
            return
        for obj in lc.collection.objects:
            self.object(obj, None, ())
        for child in lc.children:
            self.layer_collection(child)

    def collection(self, coll: bpy.types.Collection, matrix: Matrix, chain: tuple) -> None:
        if coll.hide_render:
            return
        for obj in coll.objects:
            self.object(obj, matrix, chain)
        for child in coll.children:
            self.collection(child, matrix, chain)

    def object(self, obj: bpy.types.Object, matrix: Matrix | None, chain: tuple) -> None:
        key = (obj.as_pointer(), tuple(o.as_pointer() for o in chain))
        toggles = obj.type == "LIGHT" and _any_prefix(animated_paths(obj), ("hide_render",))
        if (obj.hide_render and not toggles) or key in self.seen:
            return
        self.seen.add(key)
        world = obj.matrix_world if matrix is None else matrix @ obj.matrix_world
        if not chain:
            self.context.visible.add(obj.as_pointer())
        else:
            self.context.instanced.add((chain[0].as_pointer(), obj.as_pointer()))
        if obj.type == "LIGHT":
            self.light(obj, world, chain, toggles)
        elif obj.type in SURFACE_TYPES:
            static = not chain and not transform_animated(obj) and not shape_animated(obj)
            sphere = bounding_sphere(obj) if static else None
            for slot in obj.material_slots:
                if slot.material is not None:
                    self.context.users.setdefault(slot.material, []).append(Use(obj, sphere))
        if not chain and (any(m.type == "NODES" for m in getattr(obj, "modifiers", ()))
                          or obj.instance_type in ("VERTS", "FACES") or getattr(obj, "particle_systems", None)):
            self.evaluated.append(obj)
        if obj.instance_type == "COLLECTION" and obj.instance_collection is not None \
                and len(chain) < MAX_INSTANCE_DEPTH:
            offset = Matrix.Translation(-obj.instance_collection.instance_offset)
            self.collection(obj.instance_collection, world @ offset, chain + (obj,))

    def light(self, obj: bpy.types.Object, world: Matrix, chain: tuple, toggles: bool) -> None:
        """A light, placed by drivers on its matrix and its instancers'."""
        if not light_placed(obj, world, self.context.problems):
            return
        self.context.problems.extend(light_limits(obj))
        identity = light_id(obj, chain)
        self.context.lights[identity] = LightSource(obj, identity.where, chain=chain, toggles=toggles)


@contextlib.contextmanager
def _as_rendered(objects: list[bpy.types.Object], layer: bpy.types.ViewLayer):
    """For one evaluation, the objects' modifiers and viewport visibility as
    a render has them (the depsgraph scripts can read evaluates for the
    viewport); everything is put back as it was afterwards, and evaluated
    again at once, while the sync still ignores the updates it causes (else
    each would start another sync, and so on)."""
    changed = []
    for obj in objects:
        if obj.library is not None:
            continue
        for modifier in obj.modifiers:
            if modifier.show_viewport != modifier.show_render:
                changed.append((modifier, "show_viewport", modifier.show_viewport))
                modifier.show_viewport = modifier.show_render
        if obj.hide_viewport:
            changed.append((obj, "hide_viewport", True))
            obj.hide_viewport = False
    try:
        yield
    finally:
        for owner, attr, value in reversed(changed):
            setattr(owner, attr, value)
        if changed:
            layer.update()


def _evaluated_instances(context: RenderContext) -> None:
    """Lights and materials that only evaluation makes: Geometry Nodes
    (instances, Set Material), instancing on vertices, faces or particles."""
    layer = context.layer
    layer.update()
    depsgraph = layer.depsgraph
    known = {(m, u.obj) for m, uses in context.users.items() for u in uses}
    for inst in depsgraph.object_instances:
        obj = inst.object
        if not inst.is_instance:
            original = obj.original
            if not context.renders(original) or obj.type not in SURFACE_TYPES:
                continue
            for slot in obj.material_slots:  # evaluated slots: Set Material adds to them
                if slot.material is not None and (slot.material.original, original) not in known:
                    context.users.setdefault(slot.material.original, []).append(Use(original, None))
                    known.add((slot.material.original, original))
            continue
        parent = inst.parent.original if inst.parent is not None else None
        if parent is None or not context.renders(parent) or parent.instance_type == "COLLECTION":
            continue  # collection instances are followed by the walk, with their visibility rules
        original = obj.original
        if obj.type == "LIGHT":
            matrix = tuple(tuple(row) for row in inst.matrix_world)
            if light_placed(original, matrix, context.problems):
                identity = light_id(original, (parent,), tuple(inst.persistent_id))
                context.lights[identity] = LightSource(original, identity.where, matrix)
        elif obj.type in SURFACE_TYPES:
            for slot in obj.material_slots:
                if slot.material is not None and (slot.material.original, parent) not in known:
                    context.users.setdefault(slot.material.original, []).append(Use(None, None))
                    known.add((slot.material.original, parent))

"""Turn a Blender scene into the plain arrays the NumPy oracle takes (tests
and tools only: not shipped).

It reads the scene through the add-on's own ``scene_state`` for what
renders (lights by view layer, collection visibility, instances), and the
evaluated depsgraph for geometry, so instanced and Geometry Nodes meshes
are shaded with the material they render with.
"""

from __future__ import annotations

from dataclasses import dataclass

import bpy
import numpy as np

from bl_ext.user_default.fixed_function.addon import scene_state
import oracle
from bl_ext.user_default.fixed_function.core.lighting import LightParams, MaterialParams, SceneParams, normalize


@dataclass
class OracleScene:
    mesh: oracle.Mesh
    camera: oracle.Camera
    materials: list[MaterialParams | None]
    lights_per_material: list[list[LightParams]]
    scene: SceneParams
    blender_materials: list  # the bpy material of each entry of ``materials`` (None: no material)
    #: each triangle's corners' texture coordinates (T, 3, 2), as its
    #: material's texture reads them (``textures``; zero where none)
    coordinates: np.ndarray | None = None
    #: each material's texture as the engine samples it (``engine.textures``), or None
    textures: list | None = None
    #: each triangle's instance: its place among the depsgraph's ``object_instances`` (T,)
    instances: np.ndarray | None = None
    #: each triangle's object shares its evaluated mesh with another and is
    #: scaled unevenly (T,): Cycles instances such a mesh and interpolates its
    #: normals before the scale, where GL scales each corner's first
    object_space_normals: np.ndarray | None = None
    #: each triangle is a holdout's (T,): it hides what is behind it and
    #: shows nothing itself (transparent), as Blender defines a holdout
    holdout: np.ndarray | None = None

    def render(self, samples_per_axis: int = 1):
        return oracle.render(self.mesh, self.camera, self.materials, self.lights_per_material,
                             self.scene, samples_per_axis)


def camera_from_scene(scene: bpy.types.Scene) -> oracle.Camera:
    if scene.camera is None:
        raise ValueError(f"scene {scene.name!r} has no camera")
    render = scene.render
    scale = render.resolution_percentage  # in whole numbers, as Blender sizes its result
    width, height = render.resolution_x * scale // 100, render.resolution_y * scale // 100
    frame = np.array([tuple(v) for v in scene.camera.data.view_frame(scene=scene)], float)
    return oracle.Camera(matrix=np.array(scene.camera.matrix_world, float), frame=frame,
                         width=width, height=height, orthographic=scene.camera.data.type == "ORTHO")


def _local_triangles(evaluated: bpy.types.Object, attributes: tuple, coordinates: tuple = ()) -> tuple[np.ndarray, ...]:
    """An evaluated mesh's loop triangles in its own space: corners (T, 3,
    3), split normals, smooth flags, slot per triangle, and each named colour
    attribute at every corner (see ``_triangles``), and each texture
    coordinates spec (``engine.meshes.Coordinates``) at every corner (T, 3,
    2).  Geometry with no mesh
    to give (hair curves, point clouds, volumes) has no triangles: its
    pixels are shaded at the render's own points all the same."""
    try:
        mesh = evaluated.to_mesh()
    except RuntimeError:  # "Object does not have geometry data"
        mesh = None
    if mesh is None:
        empty = np.zeros((0, 3, 3))
        return (empty, empty, np.zeros(0, bool), np.zeros(0, np.int32), {name: empty for name in attributes},
                {spec: np.zeros((0, 3, 2)) for spec in coordinates})
    try:
        mesh.calc_loop_triangles()
        count = len(mesh.loop_triangles)
        verts = np.empty(len(mesh.vertices) * 3)
        mesh.vertices.foreach_get("co", verts)
        tri_verts = np.empty(count * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("vertices", tri_verts)
        tri_loops = np.empty(count * 3, dtype=np.int32)
        mesh.loop_triangles.foreach_get("loops", tri_loops)
        corner_normals = np.empty(len(mesh.loops) * 3)
        mesh.corner_normals.foreach_get("vector", corner_normals)  # faster than the triangles' split_normals
        split = corner_normals.reshape(-1, 3)[tri_loops]
        smooth = np.empty(count, dtype=bool)
        mesh.loop_triangles.foreach_get("use_smooth", smooth)
        mat_index = np.empty(count, dtype=np.int32)
        mesh.loop_triangles.foreach_get("material_index", mat_index)
        tri_faces = np.empty(count, dtype=np.int32)
        mesh.loop_triangles.foreach_get("polygon_index", tri_faces)
        colours = {name: _corner_colours(mesh, name, tri_verts, tri_loops, tri_faces) for name in attributes}
        local = verts.reshape(-1, 3)[tri_verts.reshape(-1, 3)]
        uvs = {spec: _corner_coordinates(mesh, spec, local, tri_loops) for spec in coordinates}
    finally:
        evaluated.to_mesh_clear()
    return local, split.reshape(-1, 3, 3), smooth, mat_index, colours, uvs


def _corner_coordinates(mesh: bpy.types.Mesh, spec: tuple, local: np.ndarray, tri_loops: np.ndarray) -> np.ndarray:
    """Texture coordinates (T, 3, 2) at each triangle's corners: a UV map
    (by name, or the one Blender renders; zero where the mesh has none),
    generated (the mesh's texture space) or object coordinates."""
    if spec[0] == "UV":
        layers = mesh.uv_layers
        layer = layers.get(spec[1]) if spec[1] else next((l for l in layers if l.active_render), None)
        if layer is None:
            return np.zeros((len(local), 3, 2))
        uv = np.empty(len(layer.uv) * 2)
        layer.uv.foreach_get("vector", uv)
        return uv.reshape(-1, 2)[tri_loops].reshape(-1, 3, 2)
    points = local
    if spec[0] == "GENERATED":
        location, size = np.array(mesh.texspace_location, float), np.array(mesh.texspace_size, float)
        points = (local - location) * np.divide(0.5, size, out=np.zeros(3), where=size != 0.0) + 0.5
    return points[..., :2].copy()


def _inverse_transpose(m: np.ndarray) -> np.ndarray | None:
    """(M^-1)^T of a 3 x 3 matrix, from its cofactors; None when singular."""
    cofactors = np.array([np.cross(m[1], m[2]), np.cross(m[2], m[0]), np.cross(m[0], m[1])])
    det = float(np.dot(m[0], cofactors[0]))
    if det == 0.0 or not np.isfinite(det):
        return None
    return cofactors / det


def _triangles(evaluated: bpy.types.Object, matrix: np.ndarray, attributes=(),
               meshes: dict | None = None, coordinates=()) -> tuple[np.ndarray, ...]:
    """World triangles, corner normals, winding, slot per triangle, and for
    each name in ``attributes`` the colour attribute at every corner
    (T, 3, 3; "" is the default colour attribute; zero where missing, as
    Cycles reads a missing attribute), and for each spec in ``coordinates``
    the texture coordinates at every corner (T, 3, 2).  ``meshes`` keeps each evaluated mesh
    read once, for the objects and instances that share it."""
    attributes, coordinates = tuple(attributes), tuple(coordinates)
    key = (evaluated.data.as_pointer() if evaluated.data is not None else evaluated.as_pointer(), attributes,
           coordinates)
    if meshes is None or key not in meshes:
        local_mesh = _local_triangles(evaluated, attributes, coordinates)
        if meshes is not None and evaluated.type == "MESH":
            meshes[key] = local_mesh
    else:
        local_mesh = meshes[key]
    local, split, smooth, mat_index, colours, uvs = local_mesh
    count = len(local)
    m = matrix
    world = local @ m[:3, :3].T + m[:3, 3]
    winding = np.sign(np.linalg.det(m[:3, :3])) or 1.0
    # Cycles bakes the object transform into the mesh: each corner normal is
    # transformed by the inverse transpose and normalized before interpolation.
    # A singular (zero-scale) transform has no inverse and draws nothing.
    normal_matrix = _inverse_transpose(m[:3, :3])
    if normal_matrix is None:
        return np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0, np.int32), {}, {}
    normals = normalize(split @ normal_matrix.T)
    # Flat faces shade with the triangle's own normal, as Cycles does.
    flat = np.cross(world[:, 1] - world[:, 0], world[:, 2] - world[:, 0]) * winding
    normals[~smooth] = flat[~smooth, None, :]
    return world, normals, np.full(count, winding), mat_index, colours, uvs


def _corner_colours(mesh: bpy.types.Mesh, name: str, tri_verts: np.ndarray, tri_loops: np.ndarray,
                    tri_faces: np.ndarray) -> np.ndarray:
    attribute = mesh.attributes.get(name or mesh.color_attributes.default_color_name or "")  # a face one too
    if attribute is None or attribute.domain not in ("POINT", "CORNER", "FACE") or "COLOR" not in attribute.data_type:
        return np.zeros((len(tri_verts) // 3, 3, 4))
    values = np.empty(len(attribute.data) * 4)
    attribute.data.foreach_get("color", values)  # linear, whatever the storage
    index = {"POINT": tri_verts, "CORNER": tri_loops, "FACE": np.repeat(tri_faces, 3)}[attribute.domain]
    return values.reshape(-1, 4)[index].reshape(-1, 3, 4)


def colour_source(material) -> str | None:
    """The current colour a material reads ("OBJECT", "ATTRIBUTE:name"), or None."""
    if material is None or not material.fixed_function.enabled:
        return None
    return scene_state.material_params(material).colour_source or None


def camera_sees(inst: bpy.types.DepsgraphObjectInstance, layer: bpy.types.ViewLayer) -> str | None:
    """What camera rays see of an instance by Blender's definition (Object
    > Visibility): None where the object or its instancer has Camera off,
    or the instancer is in an Indirect Only collection; "holdout" where
    the instancer is a holdout or in a Holdout collection; else "drawn".
    The check decides this from the scene, not from the renderer it
    verifies."""
    obj = inst.object
    parent = inst.parent if inst.is_instance and inst.parent is not None else obj
    if not obj.visible_camera or not parent.visible_camera:
        return None
    original = parent.original
    if original.holdout_get(view_layer=layer):
        return "holdout"
    return None if original.indirect_only_get(view_layer=layer) else "drawn"


def oracle_scene(scene: bpy.types.Scene, lights_for=None, layer: bpy.types.ViewLayer | None = None,
                 depsgraph: bpy.types.Depsgraph | None = None) -> OracleScene:
    """Every rendering surface of a view layer of ``scene`` (the current
    one by default) as one triangle soup.  Materials not using
    fixed-function lighting become ``None``.  ``lights_for(obj, material,
    lights)`` picks a material's lights (all that render, by default).
    The geometry is ``depsgraph``'s (the layer's own, the viewport's, by
    default; ``evaluation.for_render`` gives the final render's)."""
    if layer is None:
        layer = bpy.context.view_layer if bpy.context.scene == scene else scene.view_layers[0]
    context = scene_state.gather(scene, layer)
    if depsgraph is None:
        layer.update()
        depsgraph = layer.depsgraph
    params = scene_state.scene_params(scene)
    lights = [scene_state.light_params(src, name) for name, src in context.lights.items() if src.renders_now()]
    parts, materials, lights_per_material, index_of, blender_materials = [], [], [], {}, []
    textures, corner_uvs = [], []
    meshes: dict = {}  # evaluated meshes read once (linked duplicates, instances)

    def material_number(mat, obj) -> int:
        if mat not in index_of:
            index_of[mat] = len(materials)
            blender_materials.append(mat)
            enabled = mat is not None and mat.fixed_function.enabled
            materials.append(scene_state.material_params(mat) if enabled else None)
            lights_per_material.append(lights if lights_for is None or not enabled
                                       else lights_for(obj, mat, lights))
            textures.append(texture_source(mat) if enabled else None)
        return index_of[mat]

    sources, shared, holdouts = [], [], []
    for ordinal, inst in enumerate(depsgraph.object_instances):
        evaluated = inst.object
        if evaluated.type not in scene_state.SURFACE_TYPES:
            continue
        instancer = inst.parent.original if inst.is_instance and inst.parent is not None else None
        seen = camera_sees(inst, layer)
        if seen is None or not context.renders(evaluated.original, instancer):
            continue
        slots = [s.material.original if s.material is not None else None for s in evaluated.material_slots] or [None]
        wanted = {colour_source(mat) for mat in slots} - {None, "OBJECT"}
        numbers = [material_number(mat, evaluated.original) for mat in slots]
        specs = sorted({textures[n].coordinates for n in numbers if textures[n] is not None})
        world, normals, winding, slot_index, attributes, uvs = _triangles(
            evaluated, np.array(inst.matrix_world, float), sorted(a.partition(":")[2] for a in wanted),
            None if inst.is_instance else meshes, specs)
        global_index = np.full(len(slot_index), -1, dtype=np.int64)
        slot_index = np.minimum(slot_index, len(slots) - 1)  # Blender's clamp to the last slot
        colours = np.zeros((len(slot_index), 3, 4))
        coordinates = np.zeros((len(slot_index), 3, 2))
        for number, mat in enumerate(slots):
            global_index[slot_index == number] = numbers[number]
            if textures[numbers[number]] is not None:
                coordinates[slot_index == number] = uvs[textures[numbers[number]].coordinates][slot_index == number]
            source = colour_source(mat)
            if source == "OBJECT":
                colours[slot_index == number] = tuple(evaluated.color)
            elif source is not None:
                colours[slot_index == number] = attributes.get(source.partition(":")[2], colours)[slot_index == number]
        parts.append((world, normals, winding, global_index, colours[..., :3], colours[..., 3]))
        corner_uvs.append(coordinates)
        sources.append(np.full(len(world), ordinal, np.int64))
        holdouts.append(np.full(len(world), seen == "holdout"))
        shared.append((evaluated.data.as_pointer() if evaluated.data is not None else 0,
                       _uneven(np.array(inst.matrix_world, float)), len(world)))
    if parts:
        mesh = oracle.Mesh(*(np.concatenate(arrays) for arrays in zip(*parts)))
    else:
        mesh = oracle.Mesh(np.zeros((0, 3, 3)), np.zeros((0, 3, 3)), np.zeros(0), np.zeros(0, int), np.zeros((0, 3, 3)),
                           np.zeros((0, 3)))
    return OracleScene(mesh=mesh, camera=camera_from_scene(scene), materials=materials,
                       lights_per_material=lights_per_material, scene=params,
                       blender_materials=blender_materials,
                       coordinates=np.concatenate(corner_uvs) if corner_uvs else np.zeros((0, 3, 2)),
                       textures=textures,
                       instances=np.concatenate(sources) if sources else np.zeros(0, np.int64),
                       object_space_normals=_object_space_normals(shared),
                       holdout=np.concatenate(holdouts) if holdouts else np.zeros(0, bool))


def _uneven(matrix: np.ndarray) -> bool:
    """Whether a transform scales some directions more than others."""
    stretch = np.linalg.svd(matrix[:3, :3], compute_uv=False)
    return bool(stretch.max() - stretch.min() > 1e-6 * max(stretch.max(), 1e-300))


def _object_space_normals(shared: list) -> np.ndarray:
    """Per triangle: its object's evaluated mesh is drawn by several
    instances and this one scales it unevenly (``OracleScene.object_space_normals``)."""
    users = {}
    for pointer, _uneven_scale, _count in shared:
        users[pointer] = users.get(pointer, 0) + 1
    flags = [np.full(count, bool(pointer) and users[pointer] > 1 and uneven) for pointer, uneven, count in shared]
    return np.concatenate(flags) if flags else np.zeros(0, bool)


def texture_source(material):
    """What the engine textures ``material`` with (``engine.textures``): a
    source only where its texture environment reads a texture the engine
    draws (one it cannot draw reads the default, white and opaque, and the
    engine's report says so)."""
    from bl_ext.user_default.fixed_function.addon.engine import textures
    if material is None or material.fixed_function.texture_mode == "NONE":
        return None
    return textures.texture_source(material)[0]

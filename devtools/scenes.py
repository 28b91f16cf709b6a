"""Small scenes built through bpy, shared by tests, examples and the benchmark."""

from __future__ import annotations

from typing import Sequence

import bpy
from mathutils import Vector


def look_at(obj: bpy.types.Object, location: Sequence[float], target: Sequence[float]) -> None:
    obj.location = location
    direction = Vector(target) - Vector(location)
    obj.rotation_euler = direction.to_track_quat("-Z", "Y").to_euler()


def add_camera(scene, location=(0.0, -6.0, 0.0), target=(0.0, 0.0, 0.0), lens: float = 50.0,
               name: str = "Camera") -> bpy.types.Object:
    cam = bpy.data.objects.new(name, bpy.data.cameras.new(name))
    cam.data.lens = lens
    scene.collection.objects.link(cam)
    look_at(cam, location, target)
    scene.camera = cam
    return cam


def add_light(scene, kind: str = "POINT", location=(2.0, -3.0, 2.0), target=(0.0, 0.0, 0.0),
              name: str | None = None, color=(1.0, 1.0, 1.0), spot_size: float | None = None,
              **fixed_function) -> bpy.types.Object:
    name = name or f"{kind.title()} Light"
    data = bpy.data.lights.new(name, kind)
    data.color = color
    if spot_size is not None:
        data.spot_size = spot_size
    for key, value in fixed_function.items():
        setattr(data.fixed_function, key, value)
    obj = bpy.data.objects.new(name, data)
    scene.collection.objects.link(obj)
    look_at(obj, location, target)
    return obj


def ff_material(name: str = "FF", **fixed_function) -> bpy.types.Material:
    mat = bpy.data.materials.new(name)
    for key, value in fixed_function.items():
        setattr(mat.fixed_function, key, value)
    mat.fixed_function.enabled = True
    return mat


def add_sphere(scene, material=None, location=(0.0, 0.0, 0.0), radius: float = 1.0, segments: int = 32,
               rings: int = 16, smooth: bool = True, name: str = "Sphere") -> bpy.types.Object:
    import bmesh
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_uvsphere(bm, u_segments=segments, v_segments=rings, radius=radius)
    bm.to_mesh(mesh)
    bm.free()
    mesh.shade_smooth() if smooth else mesh.shade_flat()
    return _link(scene, name, mesh, material, location)


def add_plane(scene, material=None, location=(0.0, 0.0, 0.0), size: float = 2.0, name: str = "Plane",
              subdivisions: int = 0) -> bpy.types.Object:
    import bmesh
    mesh = bpy.data.meshes.new(name)
    bm = bmesh.new()
    bmesh.ops.create_grid(bm, x_segments=subdivisions + 1, y_segments=subdivisions + 1, size=size / 2.0)
    bm.to_mesh(mesh)
    bm.free()
    return _link(scene, name, mesh, material, location)


def _link(scene, name, mesh, material, location):
    obj = bpy.data.objects.new(name, mesh)
    if material is not None:
        mesh.materials.append(material)
    obj.location = location
    scene.collection.objects.link(obj)
    return obj

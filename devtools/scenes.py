"""Small scenes built through bpy, shared by tests, examples and the benchmark."""

from __future__ import annotations

import math
from typing import Sequence

import bpy
import numpy as np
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


def new_material(name: str) -> bpy.types.Material:
    """A new material with its node tree on every Blender (4.5 gives none
    until ``use_nodes`` is set): the extension's ``compat.new_material``."""
    from bl_ext.user_default.fixed_function.addon import compat
    return compat.new_material(name)


def ff_material(name: str = "FF", **fixed_function) -> bpy.types.Material:
    mat = new_material(name)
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


def sphere_scene(scene, material, light: str | None = "POINT", size: int | None = 24, segments: int = 16,
                 rings: int = 8, smooth: bool = True, camera: dict | None = None, samples: int = 1,
                 **light_settings) -> tuple[bpy.types.Object, bpy.types.Object | None]:
    """The scene most tests light: the camera (``add_camera``'s defaults,
    or its arguments in ``camera``), a sphere of ``segments`` x ``rings``
    at the origin in ``material``, one ``light`` of that kind (None: none)
    with ``light_settings`` (``add_light``'s arguments), rendered exactly
    at ``size`` x ``size`` with ``samples`` (None: the render settings left
    as they are); the sphere and the light."""
    add_camera(scene, **(camera or {}))
    sphere = add_sphere(scene, material, segments=segments, rings=rings, smooth=smooth)
    lamp = add_light(scene, light, **light_settings) if light is not None else None
    if size is not None:
        from . import harness
        harness.configure_exact_render(scene, size, size, samples=samples)
    return sphere, lamp


def startup(size: int = 32) -> bpy.types.Scene:
    """Blender's own startup scene (the Cube with "Material", "Light", the
    Camera), read as an artist's Blender reads it, rendered exactly at
    ``size`` x ``size``."""
    from . import harness
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    harness.configure_exact_render(scene, size, size)
    return scene


#: The lights of ``lit_sphere_scene``, by kind.
LIGHT_SETUPS = {
    "SUN": dict(kind="SUN", location=(3.0, -4.0, 3.0)),
    "POINT": dict(kind="POINT", location=(2.0, -2.5, 1.5), quadratic_attenuation=0.05, linear_attenuation=0.1),
    "SPOT": dict(kind="SPOT", location=(1.5, -3.0, 2.0), spot_size=math.radians(50), spot_exponent=8.0,
                 constant_attenuation=0.5, quadratic_attenuation=0.02),
    "AREA": dict(kind="AREA", location=(-2.0, -2.0, 2.0)),
}


def lit_sphere_scene(scene, model="BLINN_PHONG", lights=("POINT",), back_plane=True, **scene_flags):
    """A sphere and, behind it, a plane whose back the camera sees, in one
    fixed-function material ("Surface", returned), lit by ``lights``
    (``LIGHT_SETUPS``), at 40 x 40 exact render settings."""
    for key, value in scene_flags.items():
        setattr(scene.fixed_function, key, value)
    add_camera(scene, location=(0.5, -6.0, 1.0), lens=45)
    mat = ff_material("Surface", model=model, ambient=(0.2, 0.15, 0.1), diffuse=(0.8, 0.5, 0.3),
                             specular=(0.9, 0.9, 0.9), shininess=24.0, emission=(0.02, 0.0, 0.03))
    add_sphere(scene, mat, segments=24, rings=12)
    if back_plane:
        plane = add_plane(scene, mat, location=(0.0, 2.0, 0.0), size=6.0)
        plane.rotation_euler = (-math.pi / 2, 0.0, 0.0)  # normal +Y: the camera sees its back
    for name in lights:
        setup = dict(LIGHT_SETUPS[name])
        add_light(scene, name=f"{name} light", ambient=(0.1, 0.1, 0.1), **setup)
    from . import harness
    harness.configure_exact_render(scene, 40, 40)
    return mat


def lit_layers(scene, blend: str, shade_model: str = "SMOOTH", front_alpha: float = 0.4,
               middle_blend: str | None = None, colour_alpha: bool = False, subdivisions: int = 3,
               size: int = 96, light: str = "POINT") -> tuple:
    """Blended layers seen from above, lit by a point light (per vertex the
    colours vary across each face; a ``light`` of "SUN" lights each plane
    alike per vertex and per pixel): a front and a middle plane that blend,
    over an opaque back plane, none intersecting.  With ``colour_alpha``
    the front plane's ambient and diffuse colour is glColor's (a corner
    colour attribute), whose alpha runs from 0.1 to 0.9 left to right and
    differs between a face's corners.  The front and middle materials."""
    add_camera(scene, location=(0.0, 0.0, 6.0), target=(0.0, 0.0, 0.0), lens=50)
    common = dict(shade_model=shade_model, model="BLINN_PHONG", specular=(0.5, 0.5, 0.5), shininess=12.0)
    front = ff_material("Front", diffuse=(0.8, 0.4, 0.2), ambient=(0.2, 0.1, 0.1), emission=(0.05, 0.0, 0.0),
                        alpha=front_alpha, blend=blend,
                        color_material="AMBIENT_AND_DIFFUSE" if colour_alpha else "NONE", **common)
    middle = ff_material("Middle", diffuse=(0.1, 0.6, 0.5), ambient=(0.1, 0.2, 0.2), alpha=0.7,
                         blend=middle_blend or blend, **common)
    back = ff_material("Back", diffuse=(0.3, 0.3, 0.8), ambient=(0.1, 0.1, 0.3), **common)
    plane = add_plane(scene, front, location=(-0.4, 0.0, 1.0), size=1.6, name="Front", subdivisions=subdivisions)
    add_plane(scene, middle, location=(0.4, 0.0, 0.5), size=1.6, name="Middle", subdivisions=subdivisions)
    add_plane(scene, back, location=(0.0, 0.0, 0.0), size=3.0, name="Back", subdivisions=subdivisions)
    add_light(scene, light, location=(0.6, -0.8, 2.5), name="Light", ambient=(0.1, 0.1, 0.1))
    if colour_alpha:
        mesh = plane.data
        colours = mesh.color_attributes.new("Col", "FLOAT_COLOR", "CORNER")
        for loop in mesh.loops:
            x, y, _z = mesh.vertices[loop.vertex_index].co
            # the alpha differs between a face's corners: FLAT takes its last corner's
            colours.data[loop.index].color = (0.9, 0.5 + 0.2 * y, 0.3, 0.1 + 0.8 * (x + 0.8) / 1.6
                                              - 0.05 * (loop.index % 4 == 3))
        mesh.color_attributes.active_color = colours
    from . import harness
    harness.configure_exact_render(scene, size, size)
    return front, middle


def geometry_nodes_group(name: str) -> tuple[bpy.types.NodeTree, bpy.types.Node, bpy.types.Node]:
    """A new Geometry Nodes modifier group with a Geometry input and output:
    the group, its Group Input and its Group Output node."""
    tree = bpy.data.node_groups.new(name, "GeometryNodeTree")
    tree.is_modifier = True
    tree.interface.new_socket("Geometry", in_out="INPUT", socket_type="NodeSocketGeometry")
    tree.interface.new_socket("Geometry", in_out="OUTPUT", socket_type="NodeSocketGeometry")
    return tree, tree.nodes.new("NodeGroupInput"), tree.nodes.new("NodeGroupOutput")


def textured_startup_cube(size: int = 64, image_size=(8, 6), interpolation: str = "Linear",
                          float_buffer: bool = False, alpha: float | None = None, seed: int = 3,
                          link_alpha: bool | None = None, alpha_mode: str = "STRAIGHT",
                          colorspace: str | None = None) -> bpy.types.Scene:
    """Blender's startup scene whose Cube's Principled BSDF takes its Base
    Color from an Image Texture of a packed generated image (random texels,
    sRGB bytes unless ``float_buffer``; opaque, or of alpha from ``alpha``
    to 1, its Alpha output linked to Alpha too unless ``link_alpha`` is
    False), of ``alpha_mode`` (and ``colorspace``), converted as
    ``--convert-principled`` converts it and synced, rendered exactly at
    ``size`` x ``size``."""
    from . import harness
    from bl_ext.user_default.fixed_function.addon import material_setup
    bpy.ops.wm.read_homefile()
    scene = bpy.context.scene
    material = bpy.data.materials["Material"]
    width, height = image_size
    image = bpy.data.images.new("Texels", width, height, alpha=alpha is not None, float_buffer=float_buffer)
    rng = np.random.default_rng(seed)
    texels = np.c_[rng.uniform(0.05, 1.0, (width * height, 3)),
                   rng.uniform(alpha, 1.0, width * height) if alpha is not None else np.ones(width * height)]
    image.pixels.foreach_set(texels.astype(np.float32).ravel())
    image.pack()
    image.alpha_mode = alpha_mode
    if colorspace is not None:
        image.colorspace_settings.name = colorspace
    tree = material.node_tree
    principled = next(n for n in tree.nodes if n.bl_idname == "ShaderNodeBsdfPrincipled")
    node = tree.nodes.new("ShaderNodeTexImage")
    node.image, node.interpolation = image, interpolation
    tree.links.new(node.outputs["Color"], principled.inputs["Base Color"])
    if alpha is not None and link_alpha is not False:
        tree.links.new(node.outputs["Alpha"], principled.inputs["Alpha"])
    conversion = material_setup.principled_conversion(material)
    material_setup.apply_conversion(material, conversion, scene)
    material.fixed_function.enabled = True
    bpy.ops.fixed_function.sync()
    harness.configure_exact_render(scene, size, size)
    return scene

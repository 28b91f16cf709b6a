"""The course's figures as scene builders (run after the extension is loaded).

Each builder fills an empty scene (camera, lights, materials) and takes
keyword parameters for its variants; ``SCENES`` lists them by the names
the batch command (``render.py``) accepts, with their default variant.
"""

from __future__ import annotations

import math

import bpy

from devtools import scenes


def _sun_at(scene, angle_degrees: float, elevation: float = 0.0, name: str = "Sun", **props):
    """A sun whose light arrives ``angle_degrees`` away from the view
    direction (the camera looks along +Y), turning toward +X."""
    a, e = math.radians(angle_degrees), math.radians(elevation)
    direction = (math.sin(a) * math.cos(e), -math.cos(a) * math.cos(e), math.sin(e))
    return scenes.add_light(scene, "SUN", location=tuple(5.0 * c for c in direction), name=name, **props)


def example(scene, shade_model: str = "PIXEL", segments: int = 48) -> None:
    """A Blinn-Phong brass sphere and floor under a sun, an attenuated spot
    and a camera headlight; ``shade_model`` FLAT on a ``segments`` sphere
    gives GL_FLAT's faceted look."""
    scenes.add_camera(scene, location=(3.0, -6.5, 2.5), target=(0.0, 0.0, 0.3), lens=40)
    brass = scenes.ff_material("Brass", shade_model=shade_model)
    from bl_ext.user_default.fixed_function.addon import material_setup
    material_setup.apply_preset(brass, "brass")
    scenes.add_sphere(scene, brass, location=(0.0, 0.0, 0.5), segments=segments, rings=segments // 2)
    scenes.add_plane(scene, brass, location=(0.0, 0.0, -0.5), size=8.0, subdivisions=8)
    scenes.add_light(scene, "SUN", location=(-4.0, -2.0, 5.0), color=(0.6, 0.6, 0.7))
    scenes.add_light(scene, "SPOT", location=(2.5, -2.0, 3.0), target=(0.0, 0.0, 0.0),
                     spot_size=math.radians(45), spot_exponent=6.0, quadratic_attenuation=0.03,
                     color=(1.0, 0.8, 0.6))
    scenes.add_light(scene, "POINT", name="Headlight", location=(0.0, 0.0, 0.0), space="CAMERA",
                     diffuse=(0.25, 0.25, 0.25), specular=(0.3, 0.3, 0.3))


def lambert(scene, angle: float = 45.0) -> None:
    """A Lambertian sphere lit by a sun ``angle`` degrees from the view."""
    scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    mat = scenes.ff_material("Lambert", model="LAMBERT", ambient=(0.0, 0.0, 0.0), diffuse=(0.9, 0.9, 0.9))
    scenes.add_sphere(scene, mat, segments=48, rings=24)
    scene.fixed_function.global_ambient = (0.0, 0.0, 0.0)
    _sun_at(scene, angle, elevation=10.0)


SHININESS = (5.0, 10.0, 25.0, 50.0, 100.0)
SPECULAR = (0.2, 0.5, 1.0)


def phong_grid(scene, model: str = "PHONG", shade_model: str = "PIXEL", segments: int = 32) -> None:
    """Spheres varying n_shiny across and k_s down, one light; lit per
    pixel or, with ``shade_model`` SMOOTH, per vertex (Gouraud), on spheres
    of ``segments`` x ``segments / 2``."""
    cam = scenes.add_camera(scene, location=(0.0, -20.0, 0.0))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 11.0
    for row, ks in enumerate(SPECULAR):
        for col, n in enumerate(SHININESS):
            mat = scenes.ff_material(f"ks {ks} n {n:g}", model=model, diffuse=(0.55, 0.1, 0.1),
                                     specular=(ks, ks, ks), shininess=n, shade_model=shade_model)
            scenes.add_sphere(scene, mat, location=((col - 2) * 2.2, 0.0, (1 - row) * 2.2), radius=0.95,
                              segments=segments, rings=segments // 2, name=f"Sphere {row}{col}")
    _sun_at(scene, -25.0, elevation=25.0)
    scene.render.resolution_y = scene.render.resolution_x * 3 // 5


def phong_vs_blinn(scene, shininess: float = 20.0) -> None:
    """Phong with n, Blinn-Phong with 4n: about the same highlight size."""
    scenes.add_camera(scene, location=(0.0, -9.0, 0.0), lens=50)
    for x, model, n in ((-1.2, "PHONG", shininess), (1.2, "BLINN_PHONG", 4.0 * shininess)):
        mat = scenes.ff_material(f"{model} {n:g}", model=model, diffuse=(0.1, 0.25, 0.6),
                                 specular=(1.0, 1.0, 1.0), shininess=n)
        scenes.add_sphere(scene, mat, location=(x, 0.0, 0.0), segments=48, rings=24, name=model)
    _sun_at(scene, -30.0, elevation=25.0)
    scene.render.resolution_y = scene.render.resolution_x // 2


TERMS = ("ambient", "diffuse", "specular", "total")


def intensity(scene, term: str = "total", angle: float = 25.0) -> None:
    """One term of the Phong model (or their total) for a light ``angle``
    degrees from the view, as in the lecture's intensity plots."""
    scenes.add_camera(scene, location=(0.0, -6.0, 0.0))
    colours = {"ambient": (0.3, 0.3, 0.3), "diffuse": (0.6, 0.6, 0.6), "specular": (0.8, 0.8, 0.8)}
    keep = {name: (c if term in (name, "total") else (0.0, 0.0, 0.0)) for name, c in colours.items()}
    mat = scenes.ff_material("Term", model="PHONG", ambient=keep["ambient"], diffuse=keep["diffuse"],
                             specular=keep["specular"], shininess=20.0)
    scenes.add_sphere(scene, mat, segments=48, rings=24)
    scene.fixed_function.global_ambient = (1.0, 1.0, 1.0)
    _sun_at(scene, angle)


def placement(scene, space: str = "WORLD", step: int = 0) -> None:
    """The same light fixed in the world or attached to the camera, the
    camera orbiting by ``step`` x 30 degrees."""
    a = math.radians(30.0 * step - 30.0)
    scenes.add_camera(scene, location=(7.0 * math.sin(a), -7.0 * math.cos(a), 2.0), target=(0.0, 0.0, 0.3))
    mat = scenes.ff_material("Placement", model="BLINN_PHONG", diffuse=(0.3, 0.6, 0.3),
                             specular=(0.8, 0.8, 0.8), shininess=40.0)
    scenes.add_sphere(scene, mat, location=(0.0, 0.0, 0.5), segments=48, rings=24)
    scenes.add_plane(scene, mat, location=(0.0, 0.0, -0.5), size=8.0, subdivisions=8)
    if space == "CAMERA":
        scenes.add_light(scene, "POINT", name="Headlight", location=(1.0, 1.0, 0.0), space="CAMERA",
                         quadratic_attenuation=0.02)
    else:
        scenes.add_light(scene, "POINT", name="Lamp", location=(1.0, -6.0, 3.0), quadratic_attenuation=0.02)


FALLOFF = {"constant": (1.0, 0.0, 0.0), "linear": (0.0, 0.6, 0.0), "quadratic": (0.0, 0.0, 0.35)}


def falloff(scene, kind: str = "quadratic") -> None:
    """A floor under a point light with constant, linear or quadratic
    attenuation (the OpenGL attenuation node)."""
    cam = scenes.add_camera(scene, location=(0.0, 0.0, 12.0), target=(0.0, 0.0, 0.0))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 8.0
    mat = scenes.ff_material("Floor", model="LAMBERT", ambient=(0.0, 0.0, 0.0), diffuse=(1.0, 1.0, 1.0))
    scenes.add_plane(scene, mat, size=8.0, subdivisions=16)
    kc, kl, kq = FALLOFF[kind]
    scenes.add_light(scene, "POINT", location=(0.0, 0.0, 0.6), constant_attenuation=kc,
                     linear_attenuation=kl, quadratic_attenuation=kq)
    scene.fixed_function.global_ambient = (0.0, 0.0, 0.0)


def spotlights(scene, cutoff: float = 30.0, exponent: float = 2.0) -> None:
    """A floor under a spot of cutoff ``cutoff`` degrees and exponent ``exponent``."""
    cam = scenes.add_camera(scene, location=(0.0, 0.0, 12.0), target=(0.0, 0.0, 0.0))
    cam.data.type, cam.data.ortho_scale = "ORTHO", 8.0
    mat = scenes.ff_material("Floor", model="LAMBERT", ambient=(0.0, 0.0, 0.0), diffuse=(1.0, 0.95, 0.8))
    scenes.add_plane(scene, mat, size=8.0, subdivisions=16)
    scenes.add_light(scene, "SPOT", location=(0.0, 0.0, 3.0), target=(0.0, 0.0, 0.0),
                     spot_size=math.radians(2.0 * cutoff), spot_exponent=exponent)
    scene.fixed_function.global_ambient = (0.0, 0.0, 0.0)


def _checker_image(name: str, size: int = 64, squares: int = 8):
    """A two-tone wood-like checker as an image datablock (packed in the file)."""
    import numpy as np
    y, x = np.mgrid[0:size, 0:size]
    odd = ((x * squares // size) + (y * squares // size)) % 2 == 1
    grain = 0.85 + 0.15 * np.sin(x * 0.9 + np.sin(y * 0.3) * 2.0)
    rgb = np.where(odd[..., None], (0.35, 0.18, 0.07), (0.12, 0.06, 0.02)) * grain[..., None]
    pixels = np.concatenate([rgb, np.ones((size, size, 1))], axis=-1).astype(np.float32)
    image = bpy.data.images.new(name, size, size, float_buffer=True)
    image.pixels.foreach_set(pixels.ravel())
    image.pack()
    return image


def link_texture(material, colour_output, alpha_output=None) -> None:
    """Link a texture into the material's generated Texture node (after a sync)."""
    from bl_ext.user_default.fixed_function.nodes.texture import texture_node
    bpy.ops.fixed_function.sync()
    target = texture_node(material.node_tree)
    material.node_tree.links.new(colour_output, target.inputs["Texture Color"])
    if alpha_output is not None:
        material.node_tree.links.new(alpha_output, target.inputs["Texture Alpha"])


def textured(scene, separate: bool = False) -> None:
    """A dark checker image texture, modulated, on a shiny sphere and floor:
    without separate specular the highlight is darkened with the texture,
    with it the highlight stays white."""
    scene.fixed_function.separate_specular = separate
    scenes.add_camera(scene, location=(0.0, -6.5, 2.2), target=(0.0, 0.0, 0.2), lens=40)
    mat = scenes.ff_material("Textured", model="BLINN_PHONG", ambient=(0.3, 0.3, 0.3), diffuse=(1.0, 1.0, 1.0),
                             specular=(1.0, 1.0, 1.0), shininess=30.0, texture_mode="MODULATE")
    scenes.add_sphere(scene, mat, location=(0.0, 0.0, 0.5), segments=48, rings=24)
    scenes.add_plane(scene, mat, location=(0.0, 0.0, -0.5), size=6.0, subdivisions=4)
    scenes.add_light(scene, "POINT", location=(-2.0, -3.0, 3.0), quadratic_attenuation=0.02)
    _sun_at(scene, 20.0, elevation=30.0, color=(0.5, 0.5, 0.5))
    tree = mat.node_tree
    coords = tree.nodes.new("ShaderNodeTexCoord")
    image = tree.nodes.new("ShaderNodeTexImage")
    image.image = _checker_image("Checker")
    image.location = (-300.0, 300.0)
    tree.links.new(coords.outputs["Generated"], image.inputs["Vector"])
    link_texture(mat, image.outputs["Color"])


def vertex_colours(scene) -> None:
    """glColor two ways: a sphere painted through a colour attribute (ambient
    and diffuse follow it), and three spheres sharing one material whose
    colour is each object's own."""
    import numpy as np
    scenes.add_camera(scene, location=(0.0, -9.0, 1.0), target=(0.0, 0.0, 0.0), lens=40)
    painted = scenes.ff_material("Painted", specular=(0.6, 0.6, 0.6), shininess=40.0,
                                 color_material="AMBIENT_AND_DIFFUSE")
    sphere = scenes.add_sphere(scene, painted, location=(-1.3, 0.0, 0.6), segments=48, rings=24, name="Painted")
    attribute = sphere.data.color_attributes.new("Col", "FLOAT_COLOR", "POINT")
    co = np.empty(len(sphere.data.vertices) * 3)
    sphere.data.vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    hue = (np.arctan2(co[:, 1], co[:, 0]) / (2.0 * np.pi)) % 1.0
    rgb = np.clip(np.abs((hue[:, None] * 6.0 + (0.0, 4.0, 2.0)) % 6.0 - 3.0) - 1.0, 0.0, 1.0)
    rgb = rgb * (0.6 + 0.4 * (co[:, 2:3] + 1.0) / 2.0)
    attribute.data.foreach_set("color", np.concatenate([rgb, np.ones((len(rgb), 1))], axis=1).ravel())
    shared = scenes.ff_material("By Object", specular=(0.4, 0.4, 0.4), shininess=20.0,
                                color_material="AMBIENT_AND_DIFFUSE", color_source="OBJECT")
    for i, colour in enumerate(((0.9, 0.2, 0.1), (0.1, 0.7, 0.2), (0.15, 0.3, 0.9))):
        obj = scenes.add_sphere(scene, shared, location=(1.2 + (i % 2) * 1.0, 0.0, 1.1 - i * 0.9), radius=0.45,
                                segments=32, rings=16, name=f"Object {i}")
        obj.color = colour + (1.0,)
    _sun_at(scene, -30.0, elevation=30.0)
    scenes.add_light(scene, "POINT", name="Headlight", location=(0.0, 0.0, 0.0), space="CAMERA",
                     diffuse=(0.2, 0.2, 0.2), specular=(0.3, 0.3, 0.3))
    scene.render.resolution_y = scene.render.resolution_x * 3 // 4


def flythrough(scene, frames: int = 24) -> None:
    """The example scene with a fly-through recorded as camera keyframes by
    ``navigate_step`` (FLY, then MOUSELOOK)."""
    example(scene)
    camera = scene.camera
    scene.frame_start, scene.frame_end = 1, frames
    for frame in range(1, frames + 1):
        scene.frame_set(frame)
        if frame > 1:
            first_half = frame <= frames // 2
            bpy.ops.fixed_function.navigate_step(
                mode="FLY" if first_half else "MOUSELOOK",
                translate=(0.0, 0.0, -0.18) if first_half else (0.12, 0.0, -0.05),
                rotate=(0.0, math.radians(1.5), 0.0) if first_half else (0.0, 0.0, 0.0),
                mouse=(0.0, 0.0) if first_half else (6.0, -2.0))
        camera.keyframe_insert("location", frame=frame)
        camera.keyframe_insert("rotation_euler", frame=frame)
    scene.frame_set(1)


SCENES = {
    "example": example, "lambert": lambert, "phong_grid": phong_grid, "phong_vs_blinn": phong_vs_blinn,
    "intensity": intensity, "placement": placement, "falloff": falloff, "spotlights": spotlights,
    "flythrough": flythrough, "textured": textured, "vertex_colours": vertex_colours,
}

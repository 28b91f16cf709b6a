"""The manual's pictures, rendered headless through the installed extension.

    python docs/figures.py [--out docs/manual/img] [--size 160] [--only NAME ...]

Each figure is built the way an artist would build it (the add-on's
properties, its sync, its operators), rendered with the fixed-function
render settings at one sample, and written as an sRGB PNG with a caption
strip over each panel.  ``tests/test_docs.py`` runs this at a small size
and checks that it writes every picture the manual shows, so a page never
shows a picture the code can no longer make.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path
from typing import Callable

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "examples")]

from devtools import harness  # noqa: E402

BACKGROUND = 0.06  # behind transparent pixels, linear


class Figures:
    """The renders, once the extension is loaded."""

    def __init__(self, size: int, workdir: Path):
        import bpy

        from devtools import images, scenes
        import main_job
        import scenes as examples
        self.bpy, self.images, self.scenes, self.examples, self.main_job = bpy, images, scenes, examples, main_job
        self.size, self.workdir, self._count = size, workdir, 0

    # -- rendering ---------------------------------------------------------

    def render(self, build: Callable, scale: int = 1) -> np.ndarray:
        """A fresh scene built by ``build(scene)`` (which may set the height
        from the width), synced and rendered; sRGB."""
        scene = harness.new_scene()
        scene.render.resolution_x = scene.render.resolution_y = self.size * scale
        build(scene)
        harness.configure_exact_render(scene, scene.render.resolution_x, scene.render.resolution_y)
        assert self.bpy.ops.fixed_function.sync() == {"FINISHED"}
        self._count += 1
        passes, _seconds = harness.render_passes(scene, self.workdir / f"figure{self._count}.exr")
        image = harness.combined(passes)
        alpha = image[..., 3:4]
        over = image[..., :3] + BACKGROUND * (1.0 - alpha)  # the film is premultiplied: over the background
        return self.images.to_srgb(over)

    def sheet(self, panels: list[tuple[str, np.ndarray]], columns: int | None = None) -> np.ndarray:
        """Panels with their captions, side by side (sRGB in, sRGB out)."""
        scale = max(9, min(16, self.size // 10))
        captioned = [self.main_job.labelled(image, caption, scale) for caption, image in panels]
        return self.main_job.tile(captioned, columns or len(captioned))

    # -- the figures -------------------------------------------------------

    def models(self) -> np.ndarray:
        """Lambert, Phong and Blinn-Phong on one sphere under one sun."""
        def build(model, shininess):
            def scene_of(scene):
                s = self.scenes
                s.add_camera(scene, location=(0.0, -6.0, 0.0))
                mat = s.ff_material(model.title(), model=model, diffuse=(0.1, 0.25, 0.6), specular=(1.0,) * 3,
                                    shininess=shininess)
                s.add_sphere(scene, mat, segments=48, rings=24)
                s.add_light(scene, "SUN", location=(-2.0, -4.0, 3.0))
            return scene_of
        return self.sheet([(f"{label}", self.render(build(model, n)))
                           for label, model, n in (("Lambert", "LAMBERT", 0.0), ("Phong n 20", "PHONG", 20.0),
                                                   ("Blinn-Phong n 80", "BLINN_PHONG", 80.0))])

    def shade_models(self) -> np.ndarray:
        """Per Pixel, Smooth (GL_SMOOTH) and Flat (GL_FLAT) on a 16 x 8 sphere."""
        def build(shade_model):
            return lambda scene: self.examples.example(scene, shade_model=shade_model, segments=16)
        return self.sheet([(label, self.render(build(model)))
                           for label, model in (("Per Pixel", "PIXEL"), ("Smooth (Gouraud)", "SMOOTH"),
                                                ("Flat", "FLAT"))])

    def texture_modes(self) -> np.ndarray:
        """The texture environment: one image with a round alpha hole, each mode."""
        bpy = self.bpy

        def build(mode):
            def scene_of(scene):
                s = self.scenes
                s.add_camera(scene, location=(0.0, -6.0, 1.2), target=(0.0, 0.0, 0.0), lens=55)
                mat = s.ff_material("Textured", diffuse=(0.9, 0.25, 0.15), ambient=(0.2, 0.2, 0.2),
                                    specular=(0.8,) * 3, shininess=40.0, texture_mode=mode)
                s.add_sphere(scene, mat, segments=48, rings=24)
                s.add_light(scene, "SUN", location=(-2.0, -4.0, 3.0))
                if mode == "NONE":
                    return
                tree = mat.node_tree
                coords = tree.nodes.new("ShaderNodeTexCoord")
                image = tree.nodes.new("ShaderNodeTexImage")
                image.image = _decal_image(bpy)
                split, front = tree.nodes.new("ShaderNodeSeparateXYZ"), tree.nodes.new("ShaderNodeCombineXYZ")
                tree.links.new(coords.outputs["Generated"], split.inputs[0])
                tree.links.new(split.outputs["X"], front.inputs["X"])  # the image faces the camera (-Y)
                tree.links.new(split.outputs["Z"], front.inputs["Y"])
                tree.links.new(front.outputs[0], image.inputs["Vector"])
                self.examples.link_texture(mat, image.outputs["Color"], image.outputs["Alpha"])
            return scene_of
        return self.sheet([(label, self.render(build(mode)))
                           for label, mode in (("None", "NONE"), ("Modulate", "MODULATE"), ("Replace", "REPLACE"),
                                               ("Decal", "DECAL"), ("Add", "ADD"))])

    def color_material(self) -> np.ndarray:
        """glColor: a colour attribute, and each object's own colour through one material."""
        return self.sheet([("Attribute | Object Color", self.render(self.examples.vertex_colours, scale=2))])

    def light_kinds(self) -> np.ndarray:
        """Sun, Point, Spot and a Camera-space headlight over the same floor."""
        def build(kind):
            def scene_of(scene):
                s = self.scenes
                s.add_camera(scene, location=(0.0, -7.0, 4.5), target=(0.0, 0.0, 0.0), lens=35)
                mat = s.ff_material("Floor", diffuse=(0.55, 0.55, 0.5), specular=(0.3,) * 3, shininess=30.0,
                                    ambient=(0.0, 0.0, 0.0))
                s.add_plane(scene, mat, size=8.0, subdivisions=8)
                s.add_sphere(scene, mat, location=(0.0, 0.0, 0.6), radius=0.6, segments=32, rings=16)
                scene.fixed_function.global_ambient = (0.05, 0.05, 0.05)
                if kind == "SUN":
                    s.add_light(scene, "SUN", location=(-3.0, -1.0, 4.0))
                elif kind == "POINT":
                    s.add_light(scene, "POINT", location=(-1.5, -0.5, 1.5), quadratic_attenuation=0.3)
                elif kind == "SPOT":
                    s.add_light(scene, "SPOT", location=(-1.0, -1.0, 4.0), target=(0.0, 0.0, 0.0),
                                spot_size=math.radians(40), spot_exponent=4.0)
                else:
                    s.add_light(scene, "POINT", name="Headlight", location=(0.0, 0.0, 0.0), space="CAMERA",
                                quadratic_attenuation=0.02)
            return scene_of
        return self.sheet([(label, self.render(build(kind)))
                           for label, kind in (("Sun", "SUN"), ("Point", "POINT"), ("Spot", "SPOT"),
                                               ("Headlight", "CAMERA"))])

    def placement(self) -> np.ndarray:
        """The same light in World space (top) and Camera space (bottom), the camera orbiting."""
        panels = [(f"{space.title()} {30 * k - 30:+d} deg",
                   self.render(lambda scene, space=space, k=k: self.examples.placement(scene, space=space, step=k)))
                  for space in ("WORLD", "CAMERA") for k in range(3)]
        return self.sheet(panels, columns=3)

    def attenuation(self) -> np.ndarray:
        """A floor under a point light: constant, linear and quadratic attenuation."""
        return self.sheet([(kind.title(), self.render(lambda scene, kind=kind: self.examples.falloff(scene, kind)))
                           for kind in self.examples.FALLOFF])

    def spot(self) -> np.ndarray:
        """Spot cutoff (half the Spot Size) across, Spot Exponent down."""
        panels = [(f"{c} deg, exp {e}",
                   self.render(lambda scene, c=c, e=e: self.examples.spotlights(scene, cutoff=c, exponent=e)))
                  for e in (0, 16) for c in (15, 30, 45)]
        return self.sheet(panels, columns=3)

    def navigation(self) -> np.ndarray:
        """Each mode's motion from above: 16 calls of ``navigate_step`` on the
        scene camera from the same start, the camera's path and heading."""
        panels = []
        for mode, step in NAVIGATION.items():
            scene = harness.new_scene()
            camera = self.scenes.add_camera(scene, location=(0.0, -6.0, 1.0), target=(0.0, 0.0, 1.0))
            self.bpy.context.view_layer.update()
            poses = [np.array(camera.matrix_world)]
            for _ in range(16):
                assert self.bpy.ops.fixed_function.navigate_step(mode=mode, **step) == {"FINISHED"}
                self.bpy.context.view_layer.update()
                poses.append(np.array(camera.matrix_world))
            target = camera.get("ff_nav_target")
            panels.append((mode.replace("_", " ").title(), _plan_view(poses, target, self.size)))
        return self.sheet(panels)


#: Each mode's increment for the navigation figure (see ``navigate_step``).
NAVIGATION = {
    "ROTATE_TRANSLATE": dict(translate=(0.3, 0.2, 0.0), rotate=(0.0, 0.0, 0.06)),
    "LOOKAT": dict(translate=(0.5, 0.0, 0.0)),
    "ROLLING_BALL": dict(mouse=(30.0, 0.0), radius=300.0),
    "FLY": dict(translate=(0.0, 0.0, -0.45), rotate=(0.0, 0.12, 0.0)),
    "MOUSELOOK": dict(translate=(0.25, 0.0, -0.3), mouse=(-25.0, 0.0)),
}

FIGURES = ("models", "shade_models", "texture_modes", "color_material", "light_kinds", "placement",
           "attenuation", "spot", "navigation")


def _decal_image(bpy, size: int = 64):
    """Stripes in two colours, alpha 0 inside a round hole: Decal shows the
    lit surface through it."""
    if "Decal" in bpy.data.images:
        return bpy.data.images["Decal"]
    y, x = np.mgrid[0:size, 0:size] + 0.5
    stripes = ((x // (size / 8)) % 2 == 0)[..., None]
    rgb = np.where(stripes, (0.95, 0.85, 0.2), (0.1, 0.35, 0.8))
    hole = np.hypot(x - size / 2, y - size / 2) < size / 4
    alpha = np.where(hole, 0.0, 1.0)[..., None]
    image = bpy.data.images.new("Decal", size, size, alpha=True, float_buffer=True)
    image.pixels.foreach_set(np.concatenate([rgb, alpha], axis=-1).astype(np.float32).ravel())
    image.alpha_mode = "STRAIGHT"
    image.pack()
    return image


def _plan_view(poses: list[np.ndarray], target, size: int) -> np.ndarray:
    """A top view (world X right, Y up) of camera poses, fitted to them: a
    grid of 1-unit squares, the scene's centre (a unit circle at the origin),
    the path, the heading at every other pose and the look-at point."""
    import OpenImageIO as oiio
    buf = oiio.ImageBuf(np.full((size, size, 3), 0.1, np.float32))
    points = [p[:3, 3] for p in poses]
    shown = np.array([p[:2] for p in points] + [(-1.0, -1.0), (1.0, 1.0)] +
                     ([tuple(target[:2])] if target is not None else []))
    centre = (shown.min(axis=0) + shown.max(axis=0)) / 2.0
    half = max(float((shown.max(axis=0) - shown.min(axis=0)).max()) / 2.0 * 1.15, 1.0)

    def px(x, y):
        return (int(((x - centre[0]) / half * 0.5 + 0.5) * (size - 1)),
                int((0.5 - (y - centre[1]) / half * 0.5) * (size - 1)))

    for v in range(math.floor(-half - abs(centre).max()) - 1, math.ceil(half + abs(centre).max()) + 2):
        grey = (0.17, 0.17, 0.17)
        oiio.ImageBufAlgo.render_line(buf, *px(v, centre[1] - 2 * half), *px(v, centre[1] + 2 * half), grey)
        oiio.ImageBufAlgo.render_line(buf, *px(centre[0] - 2 * half, v), *px(centre[0] + 2 * half, v), grey)
    ring = [(math.cos(a), math.sin(a)) for a in np.linspace(0.0, 2.0 * math.pi, 33)]
    for (x0, y0), (x1, y1) in zip(ring[:-1], ring[1:]):
        oiio.ImageBufAlgo.render_line(buf, *px(x0, y0), *px(x1, y1), (0.5, 0.5, 0.5))
    for a, b in zip(points[:-1], points[1:]):
        oiio.ImageBufAlgo.render_line(buf, *px(a[0], a[1]), *px(b[0], b[1]), (0.95, 0.75, 0.2))
    tick = half * 0.18
    for pose in poses[::2]:
        forward = -pose[:3, 2]
        heading = forward[:2] / max(np.linalg.norm(forward[:2]), 1e-9)
        p = pose[:3, 3]
        oiio.ImageBufAlgo.render_line(buf, *px(p[0], p[1]), *px(p[0] + tick * heading[0], p[1] + tick * heading[1]),
                                      (0.3, 0.8, 1.0))
    start = px(*points[0][:2])
    oiio.ImageBufAlgo.render_box(buf, start[0] - 2, start[1] - 2, start[0] + 2, start[1] + 2, (1.0, 1.0, 1.0), True)
    if target is not None:
        t = px(target[0], target[1])
        oiio.ImageBufAlgo.render_line(buf, t[0] - 4, t[1] - 4, t[0] + 4, t[1] + 4, (1.0, 0.3, 0.3))
        oiio.ImageBufAlgo.render_line(buf, t[0] - 4, t[1] + 4, t[0] + 4, t[1] - 4, (1.0, 0.3, 0.3))
    return np.asarray(buf.get_pixels(oiio.FLOAT))[..., :3].astype(np.float32)  # drawn in display values


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "manual" / "img")
    parser.add_argument("--size", type=int, default=160, help="panel size in pixels")
    parser.add_argument("--only", nargs="*", choices=FIGURES, help="these figures only")
    args = parser.parse_args(argv)
    workdir = Path(tempfile.mkdtemp(prefix="ff-figures-"))
    harness.load_extension(workdir)
    figures = Figures(args.size, workdir)
    args.out.mkdir(parents=True, exist_ok=True)
    for name in args.only or FIGURES:
        picture = getattr(figures, name)()
        figures.images.write_image(args.out / f"{name}.png", picture, "png", srgb=False)
        print(args.out / f"{name}.png", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

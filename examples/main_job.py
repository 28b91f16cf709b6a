"""The main job: render the course's figures headless through the installed
extension, measure each against the float64 oracle, time it, and assemble
a contact sheet.

    python examples/main_job.py [--out out] [--size 128] [--engine CYCLES|EEVEE]

Writes out/<figure>.png (panels side by side), out/contact_sheet.png,
out/intensity_plot.png and out/summary.json, and prints a table of errors
and times.  Errors are at the render's own shading points (its AOVs), in
three groups: *renderer* (interior pixels), *silhouette* (touching a miss or
another material) and *band* (pixels whose n.l or spot cosine the film's
precision cannot place on one side of the switch: measurement, counted and
shown, not bounded).  Exit status 1 if a renderer or silhouette error misses
its bound (1e-4 in Cycles; 2e-3 in EEVEE, whose film is half float) or the
band holds more than 5% of a panel's covered pixels.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "examples"))

from devtools import harness, images  # noqa: E402
from devtools.compare import BAND_LIMIT, BOUNDS  # noqa: E402
from devtools.images import to_srgb  # noqa: E402


def figures():
    """figure name -> (caption, [(panel label, scene name, parameters)])"""
    import scenes as s
    return {
        "lambert": ("Lambertian sphere lit from several angles",
                    [(f"{a:g} deg", "lambert", {"angle": a}) for a in (0, 30, 60, 90, 120)]),
        "phong_grid": ("Phong: n_shiny across (5 to 100), k_s down (0.2, 0.5, 1)", [("", "phong_grid", {})]),
        "phong_vs_blinn": ("Phong n = 20 (left) against Blinn-Phong n = 80 (right)", [("", "phong_vs_blinn", {})]),
        "intensity": ("Ambient, diffuse, specular and total for light angles 60, 25 and 0 degrees",
                      [(f"{t} {a:g}", "intensity", {"term": t, "angle": a}) for a in (60, 25, 0) for t in s.TERMS]),
        "placement": ("Light fixed in the world (top) and attached to the camera (bottom) as the camera moves",
                      [(f"{space.lower()} {k}", "placement", {"space": space, "step": k})
                       for space in ("WORLD", "CAMERA") for k in range(3)]),
        "falloff": ("Constant, linear and quadratic attenuation", [(k, "falloff", {"kind": k}) for k in s.FALLOFF]),
        "spotlights": ("Spotlights: cutoff 15, 30, 45 degrees; exponent 0 (top) and 16 (bottom)",
                       [(f"{c} / {e}", "spotlights", {"cutoff": c, "exponent": e})
                        for e in (0, 16) for c in (15, 30, 45)]),
        "flythrough": ("Fly-through recorded with navigate_step: frames 1, 8, 16, 24",
                       [(f"frame {f}", "flythrough", {"frame": f}) for f in (1, 8, 16, 24)]),
        "textured": ("A dark image texture, modulated: separate specular off (left) and on (right)",
                     [(f"separate {'on' if on else 'off'}", "textured", {"separate": on}) for on in (False, True)]),
        "vertex_colours": ("glColor: a colour attribute (left), the objects' own colours, one material (right)",
                           [("", "vertex_colours", {})]),
        "example": ("Brass (the classic GL table) under a sun, a spot and a headlight", [("", "example", {})]),
        "gouraud": ("The Phong grid on 12 x 6 spheres: per pixel (top) against Gouraud, GL_SMOOTH (bottom)",
                    [(m.lower(), "phong_grid", {"shade_model": m, "segments": 12}) for m in ("PIXEL", "SMOOTH")]),
        "flat": ("GL_FLAT: the brass example on a 16 x 8 sphere, each face the colour of its last corner",
                 [("", "example", {"shade_model": "FLAT", "segments": 16})]),
    }


COLUMNS = {"intensity": 4, "placement": 3, "spotlights": 3, "gouraud": 1}
SIZE_SCALE = {"phong_grid": 4, "phong_vs_blinn": 3, "example": 2, "gouraud": 3, "flat": 2,
              "vertex_colours": 2}  # drawn larger


def render_panel(scene_name: str, params: dict, size: int, engine: str, workdir: Path):
    import scenes
    from devtools.compare import compare_render
    params = dict(params)
    frame = params.pop("frame", None)
    scene = harness.new_scene()
    scene.render.resolution_x = scene.render.resolution_y = size
    scenes.SCENES[scene_name](scene, **params)
    width, height = scene.render.resolution_x, scene.render.resolution_y
    harness.configure_exact_render(scene, width, height, engine=engine)  # High Quality Normals for EEVEE
    if frame is not None:
        scene.frame_set(frame)
    if params.get("shade_model", "PIXEL") != "PIXEL":  # lit per vertex: against the per-vertex oracle
        from devtools import vertex_adapter
        return vertex_adapter.panel_result(scene, workdir / "panel.exr")
    result = compare_render(scene, workdir / "panel.exr", raycast=False)
    return result


def tile(images: list[np.ndarray], columns: int, gap: int = 4) -> np.ndarray:
    h, w = images[0].shape[:2]
    rows = (len(images) + columns - 1) // columns
    sheet = np.zeros((rows * h + (rows - 1) * gap, columns * w + (columns - 1) * gap, 3), np.float32)
    for i, image in enumerate(images):
        r, c = divmod(i, columns)
        sheet[r * (h + gap):r * (h + gap) + h, c * (w + gap):c * (w + gap) + w] = image[..., :3]
    return sheet


def write_png(path: Path, pixels: np.ndarray, srgb: bool = True) -> None:
    images.write_image(path, pixels[..., :3], "png", srgb)


def labelled(image_srgb: np.ndarray, caption: str, scale: int = 16) -> np.ndarray:
    """The image with a caption strip above it (already sRGB)."""
    import OpenImageIO as oiio
    strip = np.full((scale + 12, image_srgb.shape[1], 3), 0.12, np.float32)
    buf = oiio.ImageBuf(np.ascontiguousarray(strip))
    oiio.ImageBufAlgo.render_text(buf, 6, scale + 4, caption, scale, "", (0.9, 0.9, 0.9))
    return np.concatenate([np.asarray(buf.get_pixels(oiio.FLOAT))[..., :3], image_srgb], axis=0)


def contact_sheet(figure_images: dict[str, tuple[str, np.ndarray]], width: int = 1100) -> np.ndarray:
    import OpenImageIO as oiio
    blocks = []
    for caption, srgb in figure_images.values():
        scale = min(1.0, width / srgb.shape[1])
        buf = oiio.ImageBuf(np.ascontiguousarray(srgb))
        if scale < 1.0:
            buf = oiio.ImageBufAlgo.resize(buf, roi=oiio.ROI(0, int(srgb.shape[1] * scale), 0,
                                                             int(srgb.shape[0] * scale), 0, 1, 0, 3))
        img = np.asarray(buf.get_pixels(oiio.FLOAT))[..., :3]
        padded = np.full((img.shape[0], width, 3), 0.06, np.float32)
        padded[:, :img.shape[1]] = img
        blocks.append(labelled(padded, caption))
        blocks.append(np.full((10, width, 3), 0.06, np.float32))
    return np.concatenate(blocks, axis=0)


def intensity_plot(path: Path, width: int = 720, height: int = 360) -> None:
    """The lecture's intensity plots as curves: along the sphere's horizontal
    equator, ambient, diffuse, specular and total (oracle, float64) for light
    angles 60, 25 and 0 degrees."""
    import OpenImageIO as oiio
    import oracle
    from bl_ext.user_default.fixed_function.core.lighting import LightParams, MaterialParams, SceneParams
    theta = np.linspace(-np.pi / 2, np.pi / 2, 400)
    normals = np.stack([np.sin(theta), -np.cos(theta), np.zeros_like(theta)], axis=-1)  # camera at -Y
    camera = np.eye(4)
    camera[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # looking along +Y
    camera[:3, 3] = (0, -6, 0)
    image = np.full((height, width, 3), 0.08, np.float32)
    buf = oiio.ImageBuf(image)
    colours = {"ambient": (0.5, 0.5, 0.5), "diffuse": (0.2, 0.6, 1.0), "specular": (1.0, 0.7, 0.2),
               "total": (1.0, 1.0, 1.0)}
    panel_w = width // 3
    for p, angle in enumerate((60.0, 25.0, 0.0)):
        a = np.radians(angle)
        axis = np.array([np.sin(a), -np.cos(a), 0.0])
        m = np.eye(4)
        m[:3, 2] = axis
        light = LightParams("sun", kind="DIRECTIONAL", matrix=tuple(map(tuple, m)))
        for term, colour in colours.items():
            k = {"ambient": (0.3,) * 3, "diffuse": (0.6,) * 3, "specular": (0.8,) * 3}
            mat = MaterialParams("m", model="PHONG", shininess=20.0,
                                 ambient=k["ambient"] if term in ("ambient", "total") else (0, 0, 0),
                                 diffuse=k["diffuse"] if term in ("diffuse", "total") else (0, 0, 0),
                                 specular=k["specular"] if term in ("specular", "total") else (0, 0, 0))
            values = oracle.shade(np.zeros_like(normals), normals, np.zeros(len(theta), bool), mat, [light],
                                  SceneParams(global_ambient=(1, 1, 1), clamp=False), camera).colour[:, 0]
            xs = p * panel_w + 20 + (theta + np.pi / 2) / np.pi * (panel_w - 40)
            ys = height - 40 - values / 1.8 * (height - 80)
            for x0, y0, x1, y1 in zip(xs[:-1], ys[:-1], xs[1:], ys[1:]):
                oiio.ImageBufAlgo.render_line(buf, int(x0), int(y0), int(x1), int(y1), colour)
        oiio.ImageBufAlgo.render_text(buf, p * panel_w + 20, 24, f"light at {angle:g} deg", 16, "", (0.9, 0.9, 0.9))
        oiio.ImageBufAlgo.render_line(buf, p * panel_w + 20, height - 40, (p + 1) * panel_w - 20, height - 40,
                                      (0.4, 0.4, 0.4))
    for i, (term, colour) in enumerate(colours.items()):
        oiio.ImageBufAlgo.render_text(buf, 20 + i * 120, height - 12, term, 15, "", colour)
    buf.write(str(path), "uint8")


def _blender_lines_to(log: Path):
    """Blender's lines (the install's, each render's "Saved:", each sync's
    "Info:"), written to descriptor 1 from C and through sys.stdout, go to
    ``log``; the stream returned is the real standard output, for the table."""
    sys.stdout.flush()
    table = os.fdopen(os.dup(1), "w", buffering=1)
    with open(log, "w") as file:
        os.dup2(file.fileno(), 1)
    return table


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "out")
    parser.add_argument("--size", type=int, default=128, help="panel size in pixels")
    parser.add_argument("--engine", choices=("CYCLES", "EEVEE"), default="CYCLES")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    table = _blender_lines_to(args.out / "blender.log")
    start = time.perf_counter()
    workdir = Path(tempfile.mkdtemp(prefix="ff-main-"))
    harness.load_extension(workdir)
    install_seconds = time.perf_counter() - start
    bound = BOUNDS[args.engine]
    summary, sheet_parts, ok = {"engine": args.engine, "bound": bound, "figures": {}}, {}, True
    print(f"{'figure':16s} {'panels':>6s} {'renderer':>9s} {'RMS':>9s} {'silhouette':>10s} "
          f"{'band px':>8s} {'band %':>7s} {'band max':>9s} {'render s':>9s}", file=table)
    for name, (caption, panels) in figures().items():
        size = args.size * SIZE_SCALE.get(name, 1)
        results = [render_panel(scene, params, size, args.engine, workdir) for _label, scene, params in panels]
        images = [r["image"] for r in results]
        columns = COLUMNS.get(name, len(images))
        picture = tile(images, columns) if len(images) > 1 else images[0][..., :3]
        write_png(args.out / f"{name}.png", picture)
        worst = max(r["aov_interior_max"] for r in results)
        silhouette = max(r["aov_silhouette_max"] for r in results)
        band = sum(r["aov_band_pixels"] for r in results)
        band_fraction = max(r["aov_band_fraction"] for r in results)
        band_max = max(r["aov_band_max"] for r in results)
        rms = float(np.sqrt(np.mean([r["aov_rms"] ** 2 for r in results])))
        seconds = sum(r["seconds"] for r in results)
        finite = all(r["finite"] for r in results)
        passed = finite and worst <= bound and silhouette <= bound and band_fraction <= BAND_LIMIT
        ok &= passed
        summary["figures"][name] = {"caption": caption, "panels": [p[0] for p in panels], "max_error": worst,
                                    "silhouette_max_error": silhouette, "band_pixels": band,
                                    "band_fraction": band_fraction, "band_max_error": band_max,
                                    "rms_error": rms, "render_seconds": seconds, "finite": finite,
                                    "film_bits": min(r["film_bits"] for r in results), "passed": passed,
                                    "image": str(args.out / f"{name}.png")}
        sheet_parts[name] = (caption, to_srgb(picture))
        print(f"{name:16s} {len(panels):6d} {worst:9.2e} {rms:9.2e} {silhouette:10.2e} {band:8d} "
              f"{100 * band_fraction:6.2f}% {band_max:9.2e} {seconds:9.3f}" + ("" if passed else "  FAIL"), file=table)
    intensity_plot(args.out / "intensity_plot.png")
    write_png(args.out / "contact_sheet.png", contact_sheet(sheet_parts), srgb=False)
    summary["install_seconds"] = install_seconds
    summary["total_seconds"] = time.perf_counter() - start
    (args.out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"contact sheet: {args.out / 'contact_sheet.png'}; total {summary['total_seconds']:.1f} s", file=table)
    bits = min(f["film_bits"] for f in summary["figures"].values())
    print(f"renderer: interior pixels; silhouette: pixels at a miss or a material change; both bound {bound:g}. "
          f"band: n.l or a spot cosine within the film's precision ({bits} bits) of its switch, the measurement's, "
          f"at most {BAND_LIMIT:.0%} of a panel (band % is the worst panel's)", file=table)
    print("main job:", "OK" if ok else f"ERROR ABOVE BOUND ({bound:g} at the render's own shading points, "
          f"or more than {BAND_LIMIT:.0%} of a panel in the band)", file=table)
    return 0 if ok else 1


if __name__ == "__main__":
    harness.exit_process(main())

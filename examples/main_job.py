"""The main job: render the example scene headless through the installed
extension, measure it against the float64 oracle and time it.

    python examples/main_job.py [--out out] [--size 160] [--engine CYCLES|EEVEE]
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402


def build_example(scene) -> None:
    """A Blinn-Phong sphere and a Phong floor under a sun, an attenuated spot
    and a camera headlight."""
    from devtools import scenes
    scenes.add_camera(scene, location=(3.0, -6.5, 2.5), target=(0.0, 0.0, 0.3), lens=40)
    brass = scenes.ff_material("Brass", model="BLINN_PHONG", ambient=(0.329, 0.224, 0.027),
                               diffuse=(0.780, 0.569, 0.114), specular=(0.992, 0.941, 0.808), shininess=27.9)
    scenes.add_sphere(scene, brass, location=(0.0, 0.0, 0.5), segments=48, rings=24)
    scenes.add_plane(scene, brass, location=(0.0, 0.0, -0.5), size=8.0, subdivisions=8)
    scenes.add_light(scene, "SUN", location=(-4.0, -2.0, 5.0), color=(0.6, 0.6, 0.7))
    scenes.add_light(scene, "SPOT", location=(2.5, -2.0, 3.0), target=(0.0, 0.0, 0.0),
                     spot_size=math.radians(45), spot_exponent=6.0, quadratic_attenuation=0.03,
                     color=(1.0, 0.8, 0.6))
    scenes.add_light(scene, "POINT", name="Headlight", location=(0.0, 0.0, 0.0), space="CAMERA",
                     diffuse=(0.25, 0.25, 0.25), specular=(0.3, 0.3, 0.3))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "out")
    parser.add_argument("--size", type=int, default=160)
    parser.add_argument("--engine", choices=("CYCLES", "EEVEE"), default="CYCLES")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)

    start = time.perf_counter()
    harness.load_extension(Path(tempfile.mkdtemp(prefix="ff-main-")))
    install_seconds = time.perf_counter() - start
    from devtools.compare import compare_render

    scene = harness.new_scene()
    build_example(scene)
    harness.configure_exact_render(scene, args.size, args.size, engine=args.engine)
    sync_start = time.perf_counter()
    import bpy
    bpy.ops.fixed_function.sync()
    sync_seconds = time.perf_counter() - sync_start
    result = compare_render(scene, args.out / "example.exr")
    png = args.out / "example.png"
    pixels = result["image"]
    write_png(png, pixels)
    summary = {
        "engine": args.engine, "size": args.size, "finite": result["finite"],
        "covered_pixels": result["covered"],
        "aov_max_error": result["aov_max"], "raycast_interior_max_error": result["ray_interior_max"],
        "raycast_silhouette_max_error": result["ray_silhouette_max"],
        "ambiguous_pixels": result["ambiguous"],
        "render_seconds": round(result["seconds"], 4), "sync_seconds": round(sync_seconds, 4),
        "install_seconds": round(install_seconds, 3), "image": str(png),
    }
    (args.out / "example.json").write_text(json.dumps(summary, indent=2))
    print(json.dumps(summary, indent=2))
    ok = result["finite"] and result["aov_max"] <= 1e-4 and result["ray_interior_max"] <= 1e-3
    print("main job:", "OK" if ok else "ERROR ABOVE BOUND (AOV 1e-4, ray-cast interior 1e-3)")
    return 0 if ok else 1


def write_png(path: Path, pixels) -> None:
    """sRGB 8-bit PNG of a linear float image, for viewing."""
    import numpy as np
    import OpenImageIO as oiio
    rgb = np.clip(pixels[..., :3], 0.0, 1.0)
    srgb = np.where(rgb <= 0.0031308, 12.92 * rgb, 1.055 * rgb ** (1 / 2.4) - 0.055)
    out = oiio.ImageOutput.create(str(path))
    out.open(str(path), oiio.ImageSpec(pixels.shape[1], pixels.shape[0], 3, "uint8"))
    out.write_image((srgb * 255.0 + 0.5).astype(np.uint8))
    out.close()


if __name__ == "__main__":
    sys.exit(main())

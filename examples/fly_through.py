"""Record a fly-through as camera keyframes with ``navigate_step`` (FLY and
MOUSELOOK increments) and render it headless.

    python examples/fly_through.py [--out out/fly] [--frames 24] [--size 96]
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "examples"))
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402


def record(scene, frames: int) -> None:
    """One keyframe per frame: a slow forward glide that turns left, then
    looks down at the sphere."""
    import bpy
    camera = scene.camera
    for frame in range(1, frames + 1):
        scene.frame_set(frame)
        if frame > 1:
            half = frame <= frames // 2
            bpy.ops.fixed_function.navigate_step(
                mode="FLY" if half else "MOUSELOOK",
                translate=(0.0, 0.0, -0.18) if half else (0.12, 0.0, -0.05),
                rotate=(0.0, math.radians(1.2), 0.0) if half else (0.0, 0.0, 0.0),
                mouse=(0.0, 0.0) if half else (6.0, -2.0))
        camera.keyframe_insert("location", frame=frame)
        camera.keyframe_insert("rotation_euler", frame=frame)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=ROOT / "out" / "fly")
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--size", type=int, default=96)
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    harness.load_extension(Path(tempfile.mkdtemp(prefix="ff-fly-")))
    import bpy
    from main_job import build_example, write_png
    scene = harness.new_scene()
    build_example(scene)
    harness.configure_exact_render(scene, args.size, args.size)
    scene.frame_start, scene.frame_end = 1, args.frames
    record(scene, args.frames)
    bpy.ops.fixed_function.sync()
    for frame in range(1, args.frames + 1):
        scene.frame_set(frame)
        passes, seconds = harness.render_passes(scene, args.out / f"{frame:04d}.exr")
        write_png(args.out / f"{frame:04d}.png", harness.combined(passes))
        print(f"frame {frame}/{args.frames}: {seconds:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())

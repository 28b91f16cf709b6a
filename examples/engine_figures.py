"""Every figure of the main job rendered by the Fixed Function engine and by
the node path in Cycles, side by side: the largest difference over interior
pixels (and its bound: 1e-4, the culling threshold, and the colour's change
over Cycles' sample box), the edge pixels counted apart, and the seconds.

    python examples/engine_figures.py [--size 64]

Exit status 1 if a pixel misses its bound.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "examples"))

from devtools import harness  # noqa: E402


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--size", type=int, default=64, help="panel size in pixels")
    args = parser.parse_args(argv)
    workdir = Path(tempfile.mkdtemp(prefix="ff-engine-figures-"))
    harness.load_extension(workdir)
    import main_job
    import scenes as examples
    from devtools import engine_check
    table = sys.stdout
    rows, ok = [], True
    for figure, (_caption, panels) in main_job.figures().items():
        worst, interior, edge, over, engine_s, cycles_s = 0.0, 0, 0, 0, 0.0, 0.0
        for _label, name, params in panels:
            params = dict(params)
            frame = params.pop("frame", None)
            scene = harness.new_scene()
            scene.render.resolution_x = scene.render.resolution_y = args.size * main_job.SIZE_SCALE.get(figure, 1)
            examples.SCENES[name](scene, **params)
            harness.configure_exact_render(scene, scene.render.resolution_x, scene.render.resolution_y)
            if frame is not None:
                scene.frame_set(frame)
            errors = engine_check.cycles_errors(scene, workdir)
            worst = max(worst, errors["max"])
            interior, edge, over = interior + errors["interior"], edge + errors["edge"], over + errors["over_bound"]
            engine_s, cycles_s = engine_s + errors["seconds"], cycles_s + errors["cycles_seconds"]
        ok &= over == 0
        rows.append(f"{figure:16s} {len(panels):6d} {worst:10.2e} {interior:9d} {edge:7d} {over:6d} "
                    f"{engine_s:9.3f} {cycles_s:9.3f}")
    print(f"{'figure':16s} {'panels':>6s} {'max diff':>10s} {'interior':>9s} {'edge':>7s} {'over':>6s} "
          f"{'engine s':>9s} {'cycles s':>9s}", file=table)
    print("\n".join(rows), file=table)
    print("engine figures:", "OK" if ok else "A PIXEL MISSES ITS BOUND", file=table)
    return 0 if ok else 1


if __name__ == "__main__":
    harness.exit_process(main())

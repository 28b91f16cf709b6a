"""Record a fly-through as camera keyframes with ``navigate_step`` (FLY,
then MOUSELOOK) and render it headless, one PNG per frame.

    python examples/fly_through.py [--out out/fly] [--frames 24] [--size 96]
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import render  # noqa: E402


def main(argv=None) -> int:
    import argparse
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", default=str(ROOT / "out" / "fly"))
    parser.add_argument("--frames", type=int, default=24)
    parser.add_argument("--size", type=int, default=96)
    args = parser.parse_args(argv)
    return render.main(["flythrough", "--frames", f"1-{args.frames}", "--resolution", f"{args.size}x{args.size}",
                        "-o", f"{args.out}/frame_####"])


if __name__ == "__main__":
    from devtools.harness import exit_process
    exit_process(main())

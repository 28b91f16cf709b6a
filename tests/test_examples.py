"""The main job renders every course figure headless, within its bound
against the oracle, and assembles the contact sheet (run once per tier:
its output is checked here whole)."""

import json
import subprocess
import sys

from conftest import ROOT
from devtools import compare


def test_main_job_renders_every_figure(tmp_path):
    result = subprocess.run([sys.executable, str(ROOT / "examples" / "main_job.py"), "--size", "40",
                             "--out", str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert set(summary["figures"]) >= {"lambert", "phong_grid", "phong_vs_blinn", "intensity", "placement",
                                       "falloff", "spotlights", "flythrough"}
    for name, figure in summary["figures"].items():
        assert figure["finite"] and figure["max_error"] <= compare.BOUNDS["CYCLES"], name
        assert (tmp_path / f"{name}.png").stat().st_size > 500
    for extra in ("contact_sheet.png", "intensity_plot.png"):
        assert (tmp_path / extra).stat().st_size > 5000
    lines = result.stdout.splitlines() + result.stderr.splitlines()  # its table, a line a figure: not Blender's
    assert lines[0].startswith("figure") and lines[-1] == "main job: OK" and len(lines) < 24, lines
    assert "Saved:" in (tmp_path / "blender.log").read_text()  # Blender's own lines went to its log


def test_fly_through_example_renders_its_frames(tmp_path):
    """``python examples/fly_through.py``, as the README runs it, on two
    small frames: the camera recorded by navigate_step moves between them."""
    import numpy as np
    import OpenImageIO as oiio
    out = tmp_path / "fly"
    result = subprocess.run([sys.executable, str(ROOT / "examples" / "fly_through.py"), "--out", str(out),
                             "--frames", "2", "--size", "32"], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    assert sorted(p.name for p in out.iterdir()) == ["frame_0001.png", "frame_0002.png"]
    first, second = (np.asarray(oiio.ImageBuf(str(out / name)).get_pixels(oiio.FLOAT))
                     for name in ("frame_0001.png", "frame_0002.png"))
    assert first[..., :3].max() > 0.2 and np.abs(first - second).max() > 0.05

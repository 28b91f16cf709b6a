"""The extension is built with Blender's tool and installed from its zip into
a throw-away user folder before bpy is first imported, exactly as an
artist's Blender would load it."""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from devtools import harness  # noqa: E402

WORKDIR = Path(tempfile.mkdtemp(prefix="ff-tests-"))
FF = harness.load_extension(WORKDIR)

import bpy  # noqa: E402

from devtools.compare import compare_render  # noqa: E402


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: EEVEE and long sweeps (run with -m slow)")


@pytest.fixture
def ff():
    return FF


@pytest.fixture
def scene():
    return harness.new_scene()


@pytest.fixture
def render(tmp_path):
    """render(scene) -> (passes, seconds), to a fresh EXR in tmp_path."""
    counter = iter(range(10_000))

    def _render(scene):
        return harness.render_passes(scene, tmp_path / f"render{next(counter)}.exr")

    return _render


@pytest.fixture
def compare(tmp_path):
    """compare(scene) -> errors of the add-on's render against the oracle
    (see devtools.compare); a render with NaN or Inf fails at once."""
    counter = iter(range(10_000))

    def _compare(scene, raycast: bool = True):
        result = compare_render(scene, tmp_path / f"compare{next(counter)}.exr", raycast)
        assert result["finite"], (f"render has NaN or Inf, or {result['unwritten_pixels']} covered pixels "
                                  "no material wrote (a shader that failed to compile)")
        return result

    return _compare

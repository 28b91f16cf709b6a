"""The shipped zip as a script user runs it: a fresh process that imports
the bpy module, installs the zip with ``package_install_files`` into its
own user folder and loads nothing from this checkout's tools
(``tests/shipped_user.py``).  Every other test goes through
``devtools/harness``, so a workaround living there would hide a shipped
backend that does not work."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from devtools import compare

ROOT = Path(__file__).resolve().parent.parent
#: OSL and SVM renders of one scene: each within Cycles' bound of the
#: oracle, so within twice that of each other.
OSL_AGAINST_SVM = 2 * compare.BOUNDS["CYCLES"]


@pytest.fixture(scope="module")
def package(tmp_path_factory):
    from devtools import harness
    try:
        harness.extension_tool()
    except RuntimeError as error:
        pytest.skip(str(error))
    return harness.build_zip(tmp_path_factory.mktemp("zip"))


def _user_process(package: Path, workdir: Path, *options: str) -> dict:
    """tests/shipped_user.py's result: a fresh process, its own user folder."""
    env = {k: v for k, v in os.environ.items() if k != "BLENDER_USER_RESOURCES"}
    result = subprocess.run([sys.executable, str(ROOT / "tests" / "shipped_user.py"), str(package), str(workdir),
                             *options], cwd=workdir, env=env, capture_output=True, text=True, timeout=300)
    lines = [line for line in result.stdout.splitlines() if line.startswith("RESULT ")]
    assert result.returncode == 0 and lines, result.stdout[-3000:] + result.stderr[-3000:]
    return json.loads(lines[-1].removeprefix("RESULT "))


def test_the_shipped_zip_renders_osl_with_its_shader_in_the_bpy_module(package, tmp_path):
    """The startup scene through the shipped batch job with --shading osl:
    Cycles renders the generated shader (a compiled Script node), the image
    is the SVM one, and nothing is said to have fallen back."""
    out = _user_process(package, tmp_path)
    assert out["loaded"] == []  # nothing of devtools, oracle or tests in the user's process
    osl, svm = out["osl"], out["svm"]
    assert osl["status"] == 0 and svm["status"] == 0, (osl, svm)
    assert osl["summary"]["shading"] == "OSL" and svm["summary"]["shading"] == "SVM"
    assert osl["compiled"], (osl["cycles_from"], osl["summary"]["warnings"])
    assert not [w for w in osl["summary"]["warnings"] if "OSL" in w], osl["summary"]["warnings"]
    assert svm["cycles_from"] != "ShaderNodeScript"
    assert out["lit"] > 0.05 and out["max_difference"] <= OSL_AGAINST_SVM, out


def test_without_the_osl_compiler_the_job_renders_svm_and_says_so(package, tmp_path):
    """Where the shader cannot be compiled (no ``oslquery``), --shading osl
    renders with SVM, the JSON says SVM and a warning says why: never the
    node tree compiled by Cycles as OSL, node by node (slower than SVM)."""
    out = _user_process(package, tmp_path, "--no-oslquery")
    osl = out["osl"]
    assert osl["status"] == 0 and osl["summary"]["shading"] == "SVM", osl
    assert any(w.startswith("Cycles renders with SVM, not OSL: the OSL shader cannot be compiled here (")
               and "oslquery" in w for w in osl["summary"]["warnings"]), osl["summary"]["warnings"]
    assert osl["cycles_from"] != "ShaderNodeScript"
    assert out["lit"] > 0.05 and out["max_difference"] == 0.0, out

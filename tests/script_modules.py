"""Helpers of the tests that run the benchmark scripts: the repository root, a script run as a user runs it, and a
script loaded as a module (for its rules and helpers)."""
from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
OPENCV_DATA = Path("/usr/share/doc/opencv-doc/examples/data")  # opencv-doc's samples (scripts/setup.sh installs them)
VTEST = OPENCV_DATA / "vtest.avi"


def run(script: str, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    """``python ROOT/script args...`` on one thread from the repository root; fails the test on a non-zero exit."""
    out = subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True, text=True, cwd=ROOT,
                         timeout=timeout, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def script_module(script: str, name: str) -> ModuleType:
    """``ROOT/script`` imported as module ``name`` (registered in ``sys.modules``, which its dataclasses need)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / script)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module

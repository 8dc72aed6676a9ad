"""Headless OpenGL backend for MuJoCo's offscreen renderer.

MuJoCo reads the ``MUJOCO_GL`` environment variable once, when ``mujoco`` is first imported, and
picks its OpenGL context (``egl``, ``osmesa`` or ``glfw``) from it. :func:`select_backend` must
therefore run before anything imports ``mujoco``; every doduo module that needs MuJoCo imports it
through :mod:`doduo.sim.engine`, which calls it first.

Headless machines without a GPU render with Mesa: ``egl`` (Mesa's surfaceless EGL platform with the
llvmpipe software rasterizer; Debian packages ``libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1``) or
``osmesa`` (``libosmesa6``). Each candidate is probed in a child process (creating a GL context can
abort the process when a library is missing), once per process.
"""
from __future__ import annotations

import functools
import os
import subprocess
import sys
from typing import Optional, Sequence

CANDIDATES = ("egl", "osmesa")
PACKAGES = "libegl1 libegl-mesa0 libgl1-mesa-dri libgbm1 libosmesa6"

_PROBE = """
import os, sys
os.environ["MUJOCO_GL"] = sys.argv[1]
import mujoco
ctx = mujoco.GLContext(16, 16)
ctx.make_current()
model = mujoco.MjModel.from_xml_string("<mujoco><worldbody><geom size='0.1'/></worldbody></mujoco>")
mujoco.MjrContext(model, mujoco.mjtFontScale.mjFONTSCALE_150)
ctx.free()
"""


class BackendError(RuntimeError):
    """No OpenGL backend can render offscreen here (the message says why for each one tried)."""


@functools.lru_cache(maxsize=None)
def probe_backend(name: str, timeout: float = 120.0) -> Optional[str]:
    """Try to create a MuJoCo GL context with ``MUJOCO_GL=name`` in a child process.

    Returns:
        None when it works, else a one-line reason (the child's last error line).
    """
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "PYOPENGL_PLATFORM")}
    try:
        res = subprocess.run([sys.executable, "-c", _PROBE, name], env=env, capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return f"timed out after {timeout:.0f} s"
    if res.returncode == 0:
        return None
    lines = [ln.strip() for ln in (res.stderr or res.stdout).splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {res.returncode}"


def current_backend() -> Optional[str]:
    """The backend MuJoCo uses or will use (``MUJOCO_GL``), None when unset."""
    value = os.environ.get("MUJOCO_GL", "").strip().lower()
    return value or None


def select_backend(candidates: Sequence[str] = CANDIDATES) -> str:
    """Choose a working headless backend and set ``MUJOCO_GL`` (and nothing else) to it.

    A ``MUJOCO_GL`` set by the user is honoured (and only checked); otherwise the first working
    entry of ``candidates`` is chosen. Once ``mujoco`` is imported its backend is fixed, so this
    then only checks the one in use.

    Raises:
        BackendError: no candidate works; the message gives each one's reason and the packages to install.
    """
    fixed = current_backend()
    if fixed is None and "mujoco" in sys.modules:
        fixed = "glfw"  # MuJoCo's default on Linux when MUJOCO_GL was unset at import
    tried = [fixed] if fixed else list(candidates)
    reasons = []
    for name in tried:
        why = probe_backend(name)
        if why is None:
            if not fixed:
                os.environ["MUJOCO_GL"] = name
            return name
        reasons.append(f"{name}: {why}")
    hint = "" if fixed else f"; install the Mesa libraries ({PACKAGES}; scripts/setup.sh does)"
    raise BackendError("no offscreen OpenGL backend works for MuJoCo (" + "; ".join(reasons) + ")" + hint)

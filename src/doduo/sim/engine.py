"""MuJoCo, imported after the headless backend is chosen (see :mod:`doduo.sim.backend`).

Import MuJoCo in doduo as ``from doduo.sim.engine import mujoco`` so that ``MUJOCO_GL`` is set
before the first ``import mujoco``. When no backend works the import still succeeds (physics needs
no OpenGL); :class:`doduo.sim.Renderer` then raises :class:`doduo.sim.backend.BackendError` with the reasons.
"""
from __future__ import annotations

from .backend import BackendError, select_backend

try:
    select_backend()
except BackendError:
    pass  # reported by Renderer(), which checks again

import mujoco  # noqa: E402  (after select_backend on purpose)


def engine_version() -> str:
    """``"MuJoCo <version>"`` of the installed engine, for reports."""
    return f"MuJoCo {mujoco.__version__}"


__all__ = ["mujoco", "engine_version"]

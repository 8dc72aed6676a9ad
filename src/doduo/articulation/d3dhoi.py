"""Reader for the D3D-HOI video dataset (Xu et al. 2021) in its documented layout.

Layout (from the dataset's README)::

    <root>/<category>/<video>/
        3d_info.txt       object pose / size at rest, CAD id, part id, focal lengths
        jointstate.txt    per-frame part motion: degrees (revolute) or cm (prismatic)
        frames/*.jpg      RGB frames
        gt_mask/*object_mask.npy   per-frame object masks
        smplv2d/ smplmesh/ joints3d/   human estimates (not read here)

``3d_info.txt`` is read as the authors' own scripts read it: the first number of each of its
first 14 lines, with lines 3-5 = global rotation as X, Y, Z Euler angles (radians, composed as
R_X R_Y R_Z), lines 6-8 = global translation (metres; the authors' evaluation multiplies by 100 for
cm), line 9 = the three object dimensions in cm, line 10 = PartNet-Mobility CAD id, line 11 =
interacting part id, lines 12-13 = focal lengths fx, fy in pixels (for 1280 x 720 frames).
``jointstate.txt`` holds one number per line (non-numeric lines are skipped). The CAD models'
``motion.json`` (PartNet-Mobility, processed by the D3D-HOI scripts) maps each part to null or
``{"type", "axis": {"origin", "direction"}, "limit": {"a", "b"}, "contact"}`` in the CAD's
canonical frame (limits in degrees for revolute joints).

Not provided by D3D-HOI: depth images and joint axes in the camera frame. Those need the CAD
meshes (licensed separately) posed by the annotation and rendered (e.g. as MuJoCo meshes with :mod:`doduo.sim`);
this module does not implement that step.
"""
from __future__ import annotations

import json
import os
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np
from scipy.spatial.transform import Rotation

PathLike = Union[str, os.PathLike]
_NUMBER = re.compile(r"[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?")
INFO_LINES = 14


@dataclass
class D3DHOIInfo:
    """Parsed ``3d_info.txt``.

    Attributes:
        euler_xyz: ``[3]`` global rotation angles about X, Y, Z (radians).
        translation: ``[3]`` global translation (metres).
        dimensions_cm: ``[3]`` object size along x, y, z (cm).
        cad_id: PartNet-Mobility model id.
        part_id: index of the interacting part.
        focal: ``(fx, fy)`` in pixels for 1280 x 720 frames.
    """

    euler_xyz: np.ndarray
    translation: np.ndarray
    dimensions_cm: np.ndarray
    cad_id: str
    part_id: int
    focal: tuple

    def rotation_matrix(self) -> np.ndarray:
        """``[3, 3]`` rotation R_X(a) R_Y(b) R_Z(c) (intrinsic X-Y-Z Euler angles)."""
        return Rotation.from_euler("XYZ", self.euler_xyz).as_matrix()


def _numbers(line: str) -> list:
    return _NUMBER.findall(line)


def read_3d_info(path: PathLike) -> D3DHOIInfo:
    """Parse a D3D-HOI ``3d_info.txt`` (see the module docstring for the line layout)."""
    lines = Path(path).read_text().splitlines()
    if len(lines) < INFO_LINES:
        raise ValueError(f"{path}: expected at least {INFO_LINES} lines in a D3D-HOI 3d_info.txt, got {len(lines)}")

    def first(i: int) -> str:
        nums = _numbers(lines[i])
        if not nums:
            raise ValueError(f"{path}: line {i + 1} ({lines[i]!r}) has no number")
        return nums[0]

    dims = _numbers(lines[9])
    if len(dims) < 3:
        raise ValueError(f"{path}: line 10 must hold the three object dimensions, got {lines[9]!r}")
    return D3DHOIInfo(
        euler_xyz=np.array([float(first(i)) for i in (3, 4, 5)]),
        translation=np.array([float(first(i)) for i in (6, 7, 8)]),
        dimensions_cm=np.array([float(v) for v in dims[:3]]),
        cad_id=first(10),
        part_id=int(float(first(11))),
        focal=(float(first(12)), float(first(13))),
    )


def read_jointstate(path: PathLike) -> np.ndarray:
    """Per-frame part motion ``[T]`` from ``jointstate.txt`` (degrees or cm; non-numeric lines skipped)."""
    vals = []
    for line in Path(path).read_text().splitlines():
        try:
            vals.append(float(line.strip()))
        except ValueError:
            continue
    return np.asarray(vals, dtype=np.float64)


def read_motion_json(path: PathLike) -> list:
    """Movable parts of a processed CAD model's ``motion.json``: one dict per non-null entry, in file
    order, with ``type``, ``origin`` [3], ``direction`` [3] (unit), ``limit`` (a, b) in radians for
    revolute and the file's units for prismatic joints, and ``contact``."""
    data = json.loads(Path(path).read_text())
    parts = []
    for key, j in data.items():
        if j is None:
            continue
        if j.get("type") not in ("revolute", "prismatic"):
            raise ValueError(f"{path}: part {key!r} has unknown joint type {j.get('type')!r}")
        d = np.asarray(j["axis"]["direction"], dtype=np.float64)
        lim = (float(j["limit"]["a"]), float(j["limit"]["b"]))
        if j["type"] == "revolute":
            lim = tuple(np.radians(lim))
        parts.append({"key": key, "type": j["type"], "origin": np.asarray(j["axis"]["origin"], dtype=np.float64),
                      "direction": d / np.linalg.norm(d), "limit": lim, "contact": j.get("contact", [])})
    return parts


@dataclass
class D3DHOIVideo:
    """One annotated video: files and per-frame joint states."""

    category: str
    name: str
    path: Path
    info: D3DHOIInfo
    joint_states: np.ndarray
    frames: list
    masks: list

    def frame(self, i: int) -> np.ndarray:
        """RGB frame ``i`` as uint8 ``[H, W, 3]``."""
        from ..io import read_image

        return read_image(self.frames[i])

    def mask(self, i: int) -> np.ndarray:
        """Object mask of frame ``i`` as bool ``[H, W]``."""
        return np.load(self.masks[i], allow_pickle=False) > 0

    def half_motion_pair(self) -> tuple[int, int, float]:
        """Two frames that span half of the video's articulated motion (as the Doduo paper chose).

        Source: the last frame before the joint state first changes; target: the first later frame
        whose state differs from the source's by at least half of the largest change in the video.

        Returns:
            ``(source index, target index, state change)`` (degrees or cm, as in jointstate.txt).
        """
        s = self.joint_states
        changed = np.nonzero(s != s[0])[0]
        if len(s) < 2 or len(changed) == 0:
            raise ValueError(f"video {self.name}: the joint state never changes")
        src = max(int(changed[0]) - 1, 0)
        delta = np.abs(s - s[src])
        half = 0.5 * delta[src:].max()
        dst = src + int(np.nonzero(delta[src:] >= half)[0][0])
        return src, dst, float(s[dst] - s[src])


def read_video(path: PathLike, category: Optional[str] = None) -> D3DHOIVideo:
    """Read one video folder ``<root>/<category>/<video>``."""
    path = Path(path)
    for f in ("3d_info.txt", "jointstate.txt"):
        if not (path / f).is_file():
            raise FileNotFoundError(f"{path} is not a D3D-HOI video folder (missing {f})")
    return D3DHOIVideo(
        category=category or path.parent.name, name=path.name, path=path, info=read_3d_info(path / "3d_info.txt"),
        joint_states=read_jointstate(path / "jointstate.txt"),
        frames=sorted((path / "frames").glob("*.jpg")), masks=sorted((path / "gt_mask").glob("*object_mask.npy")),
    )


def list_videos(root: PathLike, categories: Optional[Sequence[str]] = None) -> list:
    """All videos under ``root`` (optionally only some categories), sorted by category and name."""
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(f"D3D-HOI root folder not found: {root}")
    cats = sorted(p.name for p in root.iterdir() if p.is_dir()) if categories is None else list(categories)
    return [read_video(v, c) for c in cats for v in sorted((root / c).iterdir()) if (v / "3d_info.txt").is_file()]

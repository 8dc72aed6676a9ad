"""Depth and mask files for the articulation command line.

Depth formats (z-depth along the optical axis; 0 = invalid):

* ``.npy``: float array ``[H, W]`` in metres (integer arrays are multiplied by ``scale``).
* ``.png`` / ``.tif``: 16-bit single-channel image in millimetres by default (``scale = 0.001``
  metres per unit, the common RGB-D sensor convention).
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import cv2
import numpy as np

PathLike = Union[str, os.PathLike]
MM = 0.001  # metres per unit of a 16-bit depth PNG


def read_depth(path: PathLike, scale: float = MM) -> np.ndarray:
    """Read a depth map -> float64 ``[H, W]`` metres (see the module docstring for formats)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"depth file not found: {path}")
    if path.suffix.lower() == ".npy":
        d = np.load(path, allow_pickle=False)
        d = d.astype(np.float64) * (scale if np.issubdtype(d.dtype, np.integer) else 1.0)
    else:
        raw = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise ValueError(f"cannot decode depth image {path}; use a 16-bit PNG (mm) or a .npy file (m)")
        if raw.ndim != 2:
            raise ValueError(f"depth image {path} has {raw.shape[2]} channels; expected one 16-bit channel")
        d = raw.astype(np.float64) * scale
    if d.ndim != 2:
        raise ValueError(f"depth in {path} must be [H, W], got shape {d.shape}")
    return np.where(np.isfinite(d) & (d > 0), d, 0.0)


def write_depth_png(path: PathLike, depth: np.ndarray, scale: float = MM) -> None:
    """Write metres ``[H, W]`` as a 16-bit PNG with ``scale`` metres per unit (0 stays invalid)."""
    units = np.rint(np.nan_to_num(np.asarray(depth, dtype=np.float64)) / scale)
    if units.max(initial=0) > 65535:
        raise ValueError(f"depth {units.max() * scale:.2f} m exceeds the 16-bit range at {scale} m per unit")
    cv2.imwrite(str(path), np.clip(units, 0, 65535).astype(np.uint16))


def read_mask(path: PathLike) -> np.ndarray:
    """Read a mask image (any non-zero pixel = inside) or a ``.npy`` array -> bool ``[H, W]``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"mask file not found: {path}")
    if path.suffix.lower() == ".npy":
        m = np.load(path, allow_pickle=False)
    else:
        m = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE | cv2.IMREAD_IGNORE_ORIENTATION)  # aligned with the depth
        if m is None:
            raise ValueError(f"cannot decode mask image {path}")
    if m.ndim != 2:
        raise ValueError(f"mask must be [H, W], got shape {m.shape}")
    return m != 0


def write_sample(sample, folder: PathLike) -> dict:
    """Write a benchmark sample (:class:`doduo.articulation.rendered_pairs.ArticulationSample`) in the CLI's
    file formats: ``src.png``, ``dst.png``, ``src_depth.png``, ``dst_depth.png`` (16-bit, mm),
    ``mask.png`` and ``gt.json`` (true joint, intrinsics, camera pose, joint states, engine). Returns the
    ``gt.json`` content."""
    import json

    from PIL import Image

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    Image.fromarray(sample.src_rgb).save(folder / "src.png")
    Image.fromarray(sample.dst_rgb).save(folder / "dst.png")
    write_depth_png(folder / "src_depth.png", sample.src_depth)
    write_depth_png(folder / "dst_depth.png", sample.dst_depth)
    Image.fromarray(sample.mask.astype(np.uint8) * 255).save(folder / "mask.png")
    info = {"kind": sample.kind, "intrinsics": list(sample.intrinsics), "joint": sample.joint.to_dict(),
            "world_to_camera": np.asarray(sample.world_to_camera).tolist(),
            "states": [float(v) for v in sample.states], "engine": sample.engine}
    (folder / "gt.json").write_text(json.dumps(info, indent=2))
    return info

"""Video and query-point I/O for tracking: frames are streamed with OpenCV, never loaded whole."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Iterator, Optional, Union

import cv2
import numpy as np


def _open(path: Union[str, os.PathLike]) -> cv2.VideoCapture:
    if not Path(path).is_file():
        raise FileNotFoundError(f"video not found: {path}")
    cap = cv2.VideoCapture(str(path))
    if not cap.isOpened():
        raise ValueError(f"cannot decode video {path}; use a format OpenCV reads (mp4, avi, ...)")
    return cap


def iter_frames(path: Union[str, os.PathLike], max_frames: Optional[int] = None) -> Iterator[np.ndarray]:
    """Stream the frames of a video as uint8 RGB ``[H, W, 3]``."""
    cap = _open(path)
    try:
        i = 0
        while max_frames is None or i < max_frames:
            ok, bgr = cap.read()
            if not ok:
                break
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            i += 1
    finally:
        cap.release()


def video_info(path: Union[str, os.PathLike]) -> dict:
    """``{'frames', 'fps', 'height', 'width'}`` as the container reports them (frames may be approximate)."""
    cap = _open(path)
    info = {"frames": int(cap.get(cv2.CAP_PROP_FRAME_COUNT)), "fps": float(cap.get(cv2.CAP_PROP_FPS) or 25.0),
            "height": int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)), "width": int(cap.get(cv2.CAP_PROP_FRAME_WIDTH))}
    cap.release()
    return info


def read_frame(path: Union[str, os.PathLike], index: int) -> np.ndarray:
    """Frame ``index`` (decoded sequentially: exact for every codec)."""
    if index < 0:
        raise ValueError(f"frame index must be >= 0, got {index}")
    for i, frame in enumerate(iter_frames(path, index + 1)):
        if i == index:
            return frame
    raise ValueError(f"{path} has fewer than {index + 1} frames; choose a smaller --query-frame")


def load_points(path: Union[str, os.PathLike]) -> np.ndarray:
    """Query points ``[N, 2]`` (x, y) from ``.npy`` or a text/CSV file with two columns (header allowed)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"points file not found: {path}")
    if path.suffix == ".npy":
        try:
            pts = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise ValueError(f"{path}: not a numeric .npy array ({exc})") from None
        if not np.issubdtype(np.asarray(pts).dtype, np.number):
            raise ValueError(f"{path}: expected a numeric [N, 2] array, got dtype {pts.dtype}")
    else:
        pts = np.array(_text_points(path))
    pts = np.asarray(pts, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) == 0:
        raise ValueError(f"{path}: expected N rows of 'x, y' pixel coordinates, got shape {pts.shape}")
    if not np.isfinite(pts).all():
        raise ValueError(f"{path}: points must be finite numbers")
    return pts


def _text_points(path: Path) -> list[list[float]]:
    """Rows ``x, y`` of a text/CSV file; blank lines and one header line before the first row are skipped.

    Any other row that is not two numbers is an error naming its line (skipping it would shift
    the ids of the points after it).
    """
    rows: list[list[float]] = []
    try:
        lines = path.read_text().splitlines()
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file of 'x, y' rows") from None
    header_allowed = True
    for number, line in enumerate(lines, 1):
        parts = line.replace(",", " ").split()
        if not parts:
            continue
        try:
            values = [float(v) for v in parts]
        except ValueError:
            values = None
        if values is None and header_allowed and not rows:
            header_allowed = False
            continue
        if values is None or len(values) != 2:
            raise ValueError(f"{path} line {number}: expected two numbers 'x, y', got {line.strip()!r}")
        rows.append(values)
    return rows

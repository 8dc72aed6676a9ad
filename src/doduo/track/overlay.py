"""Overlay rendering for tracked points: streaming H.264 MP4 (PyAV) or MJPG AVI (OpenCV), or a downscaled GIF."""
from __future__ import annotations

import os
from pathlib import Path
from typing import Optional, Union

import cv2
import numpy as np
from PIL import Image

from .h264 import H264Writer


def point_colors(n: int) -> np.ndarray:
    """``[n, 3]`` uint8 RGB colours, evenly spread hues."""
    hsv = np.stack([np.linspace(0, 179, n, endpoint=False), np.full(n, 220), np.full(n, 255)], -1).astype(np.uint8)
    return cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]


class OverlayWriter:
    """Draws tracks on frames as they arrive; use as ``on_frame`` of :func:`doduo.tracking.track_video`.

    Visible points are filled discs with a short trail; points predicted occluded are small rings.
    ``.mp4`` is H.264 (yuv420p, browsers play it; :class:`~doduo.track.h264.H264Writer`) and ``.avi``
    MJPG (OpenCV), both written frame by frame; ``.gif`` keeps downscaled frames
    (longer side ``gif_side``, every ``gif_step``-th frame) and is written by :meth:`close`.

    Args:
        path: output file (``.mp4``, ``.avi`` or ``.gif``).
        fps: frame rate.
        num_points: N, for colours.
        trail: number of past positions drawn.
    """

    def __init__(self, path: Union[str, os.PathLike], fps: float, num_points: int, trail: int = 8, gif_side: int = 320, gif_step: int = 1):
        self.path = Path(path)
        if self.path.suffix.lower() not in (".mp4", ".avi", ".gif"):
            raise ValueError(f"overlay must be .mp4, .avi or .gif, got {self.path.name}")
        self.fps, self.trail, self.gif_side, self.gif_step = float(fps or 25.0), trail, gif_side, max(1, gif_step)
        self.colors = point_colors(max(1, num_points))
        self.history: list[np.ndarray] = []
        self.writer: Optional[Union[cv2.VideoWriter, H264Writer]] = None
        self.gif_frames: list[Image.Image] = []

    def __call__(self, index: int, frame: np.ndarray, points: np.ndarray, visible: np.ndarray) -> None:
        self.history = (self.history + [np.where(visible[:, None], points, np.nan)])[-self.trail:]
        img = np.ascontiguousarray(frame.copy())
        r = max(2, round(max(img.shape[:2]) / 160))
        for i, (p, v) in enumerate(zip(points, visible)):
            col = tuple(int(c) for c in self.colors[i])
            trail = [h[i] for h in self.history if np.isfinite(h[i]).all()]
            for a, b in zip(trail[:-1], trail[1:]):
                cv2.line(img, tuple(np.round(a).astype(int)), tuple(np.round(b).astype(int)), col, 1, cv2.LINE_AA)
            c = tuple(np.round(np.clip(p, -1e4, 1e4)).astype(int))
            cv2.circle(img, c, r, col, -1 if v else 1, cv2.LINE_AA)
        if self.path.suffix.lower() == ".gif":
            if index % self.gif_step == 0:
                im = Image.fromarray(img)
                s = self.gif_side / max(im.size)
                if s < 1:
                    im = im.resize((round(im.width * s), round(im.height * s)), Image.BILINEAR)
                self.gif_frames.append(im)
            return
        if self.path.suffix.lower() == ".mp4":
            if self.writer is None:
                self.writer = H264Writer(self.path, self.fps)
            self.writer.write(img)
            return
        if self.writer is None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.writer = cv2.VideoWriter(str(self.path), cv2.VideoWriter_fourcc(*"MJPG"), self.fps, (img.shape[1], img.shape[0]))
            if not self.writer.isOpened():
                raise RuntimeError(f"OpenCV cannot write {self.path}; try .mp4 or .gif")
        self.writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))

    def close(self) -> None:
        """Finish the file."""
        if isinstance(self.writer, H264Writer):
            self.writer.close()
        elif self.writer is not None:
            self.writer.release()
        if self.gif_frames:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.gif_frames[0].save(self.path, save_all=True, append_images=self.gif_frames[1:], loop=0,
                                    duration=round(1000 * self.gif_step / self.fps))

"""H.264 MP4 writing with PyAV: the video files browsers play (``<video>`` in Chromium, Firefox, Safari).

OpenCV's ``mp4v`` fourcc writes MPEG-4 Part 2, which browsers refuse. :class:`H264Writer` streams
RGB frames through FFmpeg's H.264 encoder (libx264, shipped inside the PyAV wheel) as ``yuv420p``
(the chroma layout every browser decodes) with the index at the front of the file
(``movflags=+faststart``), so a page can start playing before the whole file has arrived.
"""
from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path
from typing import Optional, Union

import numpy as np

ENCODERS = ("libx264", "h264")  # FFmpeg names, first available wins


def _fps_fraction(fps: float) -> Fraction:
    if not np.isfinite(fps) or fps <= 0:
        fps = 25.0
    return Fraction(fps).limit_denominator(1001)  # 29.97 -> 30000/1001


class H264Writer:
    """Write uint8 RGB frames ``[H, W, 3]`` to an H.264 ``.mp4`` file, one at a time.

    yuv420p needs even sizes: odd widths/heights are padded by one replicated column/row. Every frame
    must have the size of the first. Use as a context manager or call :meth:`close`.

    Args:
        path: output file (``.mp4``).
        fps: frame rate (non-positive or NaN -> 25).
        crf: libx264 constant rate factor (lower = better quality; 18 is visually lossless).
    """

    def __init__(self, path: Union[str, os.PathLike], fps: float = 25.0, crf: int = 20):
        self.path = Path(path)
        self.fps = _fps_fraction(float(fps))
        self.crf = int(crf)
        self.frames = 0
        self._container = None
        self._stream = None
        self._size: Optional[tuple[int, int]] = None  # (H, W) of the input frames

    def _open(self, h: int, w: int) -> None:
        try:
            import av
        except ImportError as exc:  # a dependency of doduo; only a broken install gets here
            raise RuntimeError("writing H.264 MP4 needs PyAV: pip install av") from exc
        for name in ENCODERS:
            try:
                av.codec.Codec(name, "w")
                break
            except Exception:
                continue
        else:
            raise RuntimeError(f"this PyAV build has no H.264 encoder (tried {', '.join(ENCODERS)}); write .avi or .gif")
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._container = av.open(str(self.path), mode="w", options={"movflags": "+faststart"})
        stream = self._container.add_stream(name, rate=self.fps)
        stream.width, stream.height = w + w % 2, h + h % 2
        stream.pix_fmt = "yuv420p"
        stream.options = {"crf": str(self.crf)} if name == "libx264" else {}
        self._stream, self._size = stream, (h, w)

    def write(self, rgb: np.ndarray) -> None:
        """Append one frame (uint8 RGB ``[H, W, 3]``)."""
        import av

        rgb = np.asarray(rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
            raise ValueError(f"frames must be uint8 RGB [H, W, 3], got {rgb.dtype} {rgb.shape}")
        if self._container is None:
            self._open(*rgb.shape[:2])
        if rgb.shape[:2] != self._size:
            raise ValueError(f"frame size {rgb.shape[:2]} differs from the first frame's {self._size}")
        h, w = self._size
        if h % 2 or w % 2:
            rgb = np.pad(rgb, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
        for packet in self._stream.encode(frame):
            self._container.mux(packet)
        self.frames += 1

    def close(self) -> None:
        """Flush the encoder and finish the file (no file is written if no frame was)."""
        if self._container is None:
            return
        for packet in self._stream.encode():
            self._container.mux(packet)
        self._container.close()
        self._container = None

    def __enter__(self) -> "H264Writer":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

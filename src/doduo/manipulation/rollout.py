"""Rollout GIFs and MP4s: the current view next to the goal view, with each chosen pick (red) and place (green)."""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np
from PIL import Image, ImageDraw


class RolloutRecorder:
    """Collects annotated frames of one episode; writes them as an animated GIF (Pillow) or an H.264 MP4 (PyAV).

    Args:
        goal_rgb: ``[H, W, 3]`` uint8 goal view, shown on the right of every frame.
    """

    def __init__(self, goal_rgb: np.ndarray):
        self.goal = np.asarray(goal_rgb, np.uint8)
        self.frames: list[Image.Image] = []
        self.durations: list[int] = []
        self.decisions = 0

    def _compose(self, rgb: np.ndarray, text: str) -> Image.Image:
        img = Image.fromarray(np.concatenate([np.asarray(rgb, np.uint8), self.goal], axis=1))
        ImageDraw.Draw(img).text((4, 2), text, fill=(255, 255, 255))
        return img

    def add_decision(self, rgb: np.ndarray, action) -> None:
        """A frame showing the chosen pixel pair on the current view (and its target on the goal view)."""
        self.decisions += 1
        img = self._compose(rgb, "done" if action.done else f"action {self.decisions}")
        if action.valid:
            d = ImageDraw.Draw(img)
            w = self.goal.shape[1]
            (px, py), (qx, qy) = action.pick_px, action.place_px
            d.line([(px, py), (qx, qy)], fill=(255, 255, 0), width=1)
            d.ellipse([px - 3, py - 3, px + 3, py + 3], outline=(255, 0, 0), width=2)
            d.ellipse([qx - 3, qy - 3, qx + 3, qy + 3], outline=(0, 255, 0), width=2)
            d.ellipse([qx + w - 3, qy - 3, qx + w + 3, qy + 3], outline=(0, 255, 0), width=2)
        self.frames.append(img)
        self.durations.append(600)

    def add_motion(self, frames: Sequence[np.ndarray]) -> None:
        """Frames of the object moving during the action."""
        for f in frames:
            self.frames.append(self._compose(f, ""))
            self.durations.append(80)

    def add_final(self, rgb: np.ndarray, success: bool) -> None:
        """The final state, labelled with the outcome."""
        self.frames.append(self._compose(rgb, "success" if success else "failure"))
        self.durations.append(1500)

    def save(self, path: Path) -> Path:
        """Write the GIF (looping) and return its path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.frames[0].save(path, save_all=True, append_images=self.frames[1:], duration=self.durations, loop=0)
        return path

    def save_mp4(self, path: Path, frame_ms: int = 80) -> Path:
        """Write the frames as an H.264 MP4 at ``1000 / frame_ms`` fps (each frame repeated for its duration)."""
        from ..track.h264 import H264Writer

        with H264Writer(path, fps=1000.0 / frame_ms) as out:
            for img, ms in zip(self.frames, self.durations):
                rgb = np.asarray(img.convert("RGB"))
                for _ in range(max(1, int(round(ms / frame_ms)))):
                    out.write(rgb)
        return Path(path)

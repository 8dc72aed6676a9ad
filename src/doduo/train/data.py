"""Frame-pair dataset: target 1-3 s (or n frames) from the source, independent resize + crop per frame.

Sample ``n`` of a run is a pure function of ``(seed, n)``: which clip, which source frame, which
target offset and which crops. The data position of a run is therefore one integer (the number of
batches consumed), saved in checkpoints; :class:`PositionSampler` restarts from it, and each DDP rank
takes its own slice of every global batch.
"""
from __future__ import annotations

import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator, Optional, Sequence

import cv2
import numpy as np
import torch
from PIL import Image
from torch.utils.data import Dataset, Sampler

from .config import DataConfig
from .media import Clip


@dataclass(frozen=True)
class Crop:
    """A crop of a frame resized to ``size`` (H, W): rows ``top:top+h``, cols ``left:left+w``."""

    size: tuple[int, int]
    top: int
    left: int
    h: int
    w: int

    def key(self) -> str:
        return f"{self.size[0]}x{self.size[1]}+{self.top}+{self.left}+{self.h}x{self.w}"


@dataclass(frozen=True)
class PairSpec:
    """One training sample: clip index, source / target frame indices and their crops."""

    clip: int
    src: int
    dst: int
    crop_src: Crop
    crop_dst: Crop


def frame_key(clip: Clip, frame: int, crop: Crop) -> str:
    """Identity of one cropped frame (keys the feature / segment caches)."""
    return f"{clip.name}|{frame}|{crop.key()}"


def stable_hash(text: str) -> int:
    """A process-independent 32-bit hash (Python's ``hash`` is salted per process)."""
    return zlib.crc32(text.encode())


def offsets_for(clip: Clip, cfg: DataConfig) -> np.ndarray:
    """Allowed target offsets (frames) for ``clip``: the interval, both signs, on the frame stride."""
    if cfg.interval_frames is not None:
        lo, hi = cfg.interval_frames
    elif cfg.interval_seconds is not None:
        lo, hi = (int(round(s * clip.fps)) for s in cfg.interval_seconds)
    else:
        raise ValueError("set data.interval_frames or data.interval_seconds")
    lo, hi = max(1, int(lo)), max(1, int(hi))
    if hi < lo:
        raise ValueError(f"data interval: max {hi} < min {lo}")
    s = max(1, cfg.frame_stride)
    offs = np.arange(lo, hi + 1)
    offs = offs[offs % s == 0]
    if offs.size == 0:  # stride coarser than the interval: nearest multiple
        offs = np.array([max(s, int(round((lo + hi) / 2 / s)) * s)])
    return np.concatenate([-offs[::-1], offs]) if cfg.both_directions else offs


class PairDataset(Dataset):
    """Deterministic frame pairs from a list of clips.

    Items are dicts: ``src``/``dst`` float ``[3, H, W]`` in [0, 1] (crop size), ``seg`` int64
    ``[H, W]`` instance ids of the source (-1 = no segment; all -1 with ``has_seg=False`` when the
    segments are computed later from features), ``src_key``/``dst_key`` cache keys, and ``index``.
    """

    def __init__(self, clips: Sequence[Clip], cfg: DataConfig, seed: int, length: int = 10**9) -> None:
        self.clips = list(clips)
        self.cfg = cfg
        self.seed = int(seed)
        self.length = int(length)
        if any(b < c for b, c in zip(cfg.base_size, cfg.crop_size)):
            raise ValueError(f"data.crop_size {cfg.crop_size} larger than data.base_size {cfg.base_size}")
        self.n_frames: list[int] = []  # frames used per clip
        self.offsets: list[np.ndarray] = []
        self.sources: list[np.ndarray] = []  # frames with at least one valid target
        for clip in self.clips:
            n = clip.num_frames if cfg.max_frames_per_clip <= 0 else min(clip.num_frames, cfg.max_frames_per_clip)
            frames = np.arange(0, n, max(1, cfg.frame_stride))
            offs = offsets_for(clip, cfg)
            ok = [f for f in frames if np.any((f + offs >= 0) & (f + offs < n))]
            self.n_frames.append(int(n))
            self.offsets.append(offs)
            self.sources.append(np.array(ok, dtype=np.int64))
        weights = np.array([len(s) for s in self.sources], dtype=np.float64)
        if weights.sum() == 0:
            raise ValueError("no frame pairs: every clip is shorter than the target interval; lower data.interval_*")
        self.clip_prob = weights / weights.sum()

    def __len__(self) -> int:
        return self.length

    def _crop(self, rng: np.random.Generator, clip: int, frame: int) -> Crop:
        (bh, bw), (ch, cw) = self.cfg.base_size, self.cfg.crop_size
        if self.cfg.crops_per_frame > 0:  # one of n fixed crops of this frame
            j = int(rng.integers(self.cfg.crops_per_frame))
            rng = np.random.default_rng([self.seed, stable_hash(self.clips[clip].name), frame, j])
        return Crop((bh, bw), int(rng.integers(bh - ch + 1)), int(rng.integers(bw - cw + 1)), ch, cw)

    def spec(self, n: int) -> PairSpec:
        """The pair of sample ``n`` (pure function of ``seed`` and ``n``)."""
        rng = np.random.default_rng([self.seed, int(n)])
        c = int(rng.choice(len(self.clips), p=self.clip_prob))
        src = int(rng.choice(self.sources[c]))
        offs = self.offsets[c]
        n_frames = self.n_frames[c]
        valid = offs[(src + offs >= 0) & (src + offs < n_frames)]
        dst = int(src + rng.choice(valid))
        return PairSpec(c, src, dst, self._crop(rng, c, src), self._crop(rng, c, dst))

    def crop_frame(self, clip: int, frame: int, crop: Crop) -> np.ndarray:
        """Read, resize and crop one frame -> uint8 ``[h, w, 3]``."""
        img = self.clips[clip].read(frame)
        return apply_crop(img, crop, cv2.INTER_AREA if img.shape[0] > crop.size[0] else cv2.INTER_LINEAR)

    def segments(self, clip: int, frame: int, crop: Crop) -> Optional[np.ndarray]:
        """Instance ids ``[h, w]`` of a cropped frame from the mask tree / quadrants, else None."""
        mode = self.cfg.segments
        if mode == "auto":
            mode = "png" if self.cfg.seg_dir else "kmeans"
        if mode == "quadrants":
            return quadrant_ids(crop.h, crop.w)
        if mode == "png":
            if not self.cfg.seg_dir:
                raise ValueError("data.segments='png' needs data.seg_dir")
            c = self.clips[clip]
            path = Path(self.cfg.seg_dir) / c.name / f"{c.frame_name(frame)}.png"
            if not path.is_file():
                raise FileNotFoundError(f"segment mask {path} missing; run `doduo train cache` or fix data.seg_dir")
            ids = np.array(Image.open(path))
            if ids.ndim != 2:
                raise ValueError(f"{path}: expected a single-channel PNG of instance ids, got shape {ids.shape}")
            return apply_crop(ids.astype(np.int32), crop, cv2.INTER_NEAREST)
        if mode == "kmeans":
            return None
        raise ValueError(f"unknown data.segments {mode!r}; use auto, png, kmeans or quadrants")

    def __getitem__(self, n: int) -> dict:
        s = self.spec(n)
        src = self.crop_frame(s.clip, s.src, s.crop_src)
        dst = self.crop_frame(s.clip, s.dst, s.crop_dst)
        ids = self.segments(s.clip, s.src, s.crop_src)
        has_seg = ids is not None
        if ids is None:
            ids = np.full(src.shape[:2], -1, dtype=np.int64)
        clip = self.clips[s.clip]
        return {
            "src": torch.from_numpy(src).permute(2, 0, 1).float() / 255.0,  # [3, H, W]
            "dst": torch.from_numpy(dst).permute(2, 0, 1).float() / 255.0,  # [3, H, W]
            "seg": torch.from_numpy(ids.astype(np.int64)),  # [H, W]
            "has_seg": has_seg,
            "src_key": frame_key(clip, s.src, s.crop_src),
            "dst_key": frame_key(clip, s.dst, s.crop_dst),
            "index": int(n),
        }


def apply_crop(img: np.ndarray, crop: Crop, interpolation: int) -> np.ndarray:
    """Resize ``img`` [H0, W0(, C)] to ``crop.size`` then cut the crop -> [h, w(, C)]."""
    h0, w0 = img.shape[:2]
    if (h0, w0) != tuple(crop.size):
        img = cv2.resize(img, (crop.size[1], crop.size[0]), interpolation=interpolation)
    return np.ascontiguousarray(img[crop.top:crop.top + crop.h, crop.left:crop.left + crop.w])


def quadrant_ids(h: int, w: int) -> np.ndarray:
    """Ids 0..3 for top-left, top-right, bottom-left, bottom-right quadrants -> int64 ``[h, w]``."""
    ids = np.zeros((h, w), dtype=np.int64)
    ids[:h // 2, w // 2:] = 1
    ids[h // 2:, :w // 2] = 2
    ids[h // 2:, w // 2:] = 3
    return ids


def one_hot_segments(ids: torch.Tensor, num: int = 32) -> torch.Tensor:
    """Instance ids ``[B, H, W]`` -> one-hot ``[B, num, H, W]`` float; ids < 0 or >= num are dropped."""
    valid = (ids >= 0) & (ids < num)  # [B, H, W]
    idx = torch.where(valid, ids, torch.zeros_like(ids))
    out = torch.nn.functional.one_hot(idx.long(), num).permute(0, 3, 1, 2).float()  # [B, num, H, W]
    return out * valid[:, None].float()


class PositionSampler(Sampler[int]):
    """Sample indices of a run from batch ``start`` on; rank ``r`` takes its slice of each global batch.

    Global batch ``t`` holds samples ``t * B * world ... (t + 1) * B * world - 1``; rank ``r`` gets
    ``t * B * world + r * B + [0, B)``. Resuming at batch ``t`` reproduces the same stream.
    """

    def __init__(self, start: int, stop: int, batch_size: int, rank: int = 0, world: int = 1) -> None:
        self.start, self.stop, self.batch_size, self.rank, self.world = start, stop, batch_size, rank, world

    def __iter__(self) -> Iterator[int]:
        b = self.batch_size
        for t in range(self.start, self.stop):
            base = t * b * self.world + self.rank * b
            yield from range(base, base + b)

    def __len__(self) -> int:
        return max(0, self.stop - self.start) * self.batch_size

"""Synthetic-pair dataset and its mixture with real video pairs.

:class:`SyntheticDataset` renders sample ``n`` (a pure function of ``(seed, n)``) with
:func:`doduo.train.synthetic.render_pair` from unlabeled photos and training-video frames.
:class:`MixedDataset` decides per *global batch* whether it is synthetic (probability
``synthetic.ratio``) or a real video pair batch, so every batch is homogeneous, all DDP ranks agree on
its kind and a resumed run sees the same stream.
"""
from __future__ import annotations

from dataclasses import replace
from typing import Optional, Sequence

import numpy as np
import torch
from torch.utils.data import Dataset

from .config import DataConfig, SyntheticConfig
from .data import PairDataset, stable_hash
from .media import Clip, PhotoCollection
from .synthetic import MotionRanges, SyntheticPair, fit_background, flow_at_cells, render_pair

SMALL_MOTION_MAX = 0.2  # "small motion" pairs shrink every motion range by a factor in (0, 0.2]
SMALL_LAYER_SIZE = (0.08, 0.2)  # "small layers" pairs: a layer's side, share of the crop's longer side ...
SMALL_LAYER_SHIFT = 0.4  # ... moved up to this share of the crop's longer side (a peg across a robot's view)


def motion_ranges(cfg: SyntheticConfig) -> MotionRanges:
    """The rendering ranges of a synthetic config."""
    return MotionRanges(max_shift=cfg.max_shift, max_rotation=cfg.max_rotation, scale=(float(cfg.scale[0]), float(cfg.scale[1])),
                        perspective=cfg.perspective, nonrigid=cfg.nonrigid, max_layers=cfg.max_layers,
                        layer_rotation=cfg.layer_rotation, photometric=cfg.photometric)


def ordinary(r: MotionRanges) -> MotionRanges:
    """``r`` with the frame's and the layers' rotation, the zoom and the perspective of :class:`MotionRanges`' defaults."""
    d = MotionRanges()
    return replace(r, max_rotation=d.max_rotation, scale=d.scale, perspective=d.perspective, layer_rotation=d.layer_rotation)


def small_layers(r: MotionRanges) -> MotionRanges:
    """``r`` with small layers moving far (:data:`SMALL_LAYER_SIZE`, :data:`SMALL_LAYER_SHIFT`): small objects
    that move much more than their own size, which the default's teacher labels badly (issue 23)."""
    return replace(r, layer_size=SMALL_LAYER_SIZE, layer_shift=SMALL_LAYER_SHIFT)


def shrink(r: MotionRanges, f: float) -> MotionRanges:
    """Motion ranges scaled by ``f`` (scale and rotation too), appearance changes kept."""
    return replace(r, max_shift=r.max_shift * f, max_rotation=r.max_rotation * f,
                   scale=(r.scale[0] ** f, r.scale[1] ** f), perspective=r.perspective * f, nonrigid=r.nonrigid * f,
                   layer_shift=r.layer_shift * f, layer_rotation=r.layer_rotation * f)


def pair_to_item(p: SyntheticPair, index: int) -> dict:
    """Tensors of one rendered pair (``flow_cells``/``valid_cells`` on the 1/8 grid, in grid cells)."""
    cells, cells_ok = flow_at_cells(p.flow, p.valid)
    return {
        "src": torch.from_numpy(p.src).permute(2, 0, 1).float() / 255.0,  # [3, H, W]
        "dst": torch.from_numpy(p.dst).permute(2, 0, 1).float() / 255.0,  # [3, H, W]
        "flow": torch.from_numpy(p.flow).permute(2, 0, 1).contiguous(),  # [2, H, W] pixels
        "valid": torch.from_numpy(p.valid),  # [H, W] bool
        "flow_cells": torch.from_numpy(cells).permute(2, 0, 1).contiguous(),  # [2, h, w] grid cells
        "valid_cells": torch.from_numpy(cells_ok),  # [h, w] bool
        "surface": torch.from_numpy(p.surface if p.surface is not None else np.zeros(p.valid.shape, np.int32)).long(),  # [H, W]
        "index": int(index),
    }


class SyntheticDataset(Dataset):
    """Rendered pairs with exact flow from photos (``photo_ids`` of ``photos``) and clip frames.

    Args:
        photos: the photo collection (may be empty when ``clips`` are given).
        photo_ids: which photos may be used (the training split, or the held-out split for validation).
        clips: training clips whose frames also serve as backgrounds (share ``cfg.video_backgrounds``).
        cfg: synthetic ranges and mixing.
        size: crop (H, W).
        seed: run seed.
        cache_size: decoded photos kept in memory (per worker process).
    """

    def __init__(self, photos: Optional[PhotoCollection], photo_ids: Sequence[int], clips: Sequence[Clip],
                 cfg: SyntheticConfig, size: Sequence[int], seed: int, length: int = 10**9, cache_size: int = 256) -> None:
        self.photos, self.photo_ids, self.clips = photos, list(photo_ids), list(clips)
        if not self.photo_ids and not self.clips:
            raise ValueError("synthetic pairs need photos (synthetic.photo_dirs) or training clips")
        self.cfg, self.size, self.seed, self.length = cfg, (int(size[0]), int(size[1])), int(seed), int(length)
        self.ranges = motion_ranges(cfg)
        self._cache: dict[tuple, np.ndarray] = {}
        self._cache_size = cache_size

    def __len__(self) -> int:
        return self.length

    def _image(self, rng: np.random.Generator, from_video: bool) -> np.ndarray:
        if from_video or not self.photo_ids:
            c = int(rng.integers(len(self.clips)))
            key = ("clip", c, int(rng.integers(self.clips[c].num_frames)))
        else:
            key = ("photo", int(rng.choice(self.photo_ids)))
        img = self._cache.get(key)
        if img is None:
            img = self.clips[key[1]].read(key[2]) if key[0] == "clip" else self.photos.read(key[1])
            if len(self._cache) >= self._cache_size:
                self._cache.pop(next(iter(self._cache)))
            self._cache[key] = img
        return img

    def render(self, n: int) -> SyntheticPair:
        """The rendered pair of sample ``n``."""
        rng = np.random.default_rng([self.seed, stable_hash("synthetic"), int(n)])
        use_video = bool(self.clips) and rng.random() < self.cfg.video_backgrounds
        background = fit_background(self._image(rng, use_video), self.size, rng, zoom=(1.0, 2.5))
        n_layers = int(rng.integers(0, self.ranges.max_layers + 1)) if self.photo_ids else 0
        layers = [self._image(rng, False) for _ in range(n_layers)]
        ranges = self.ranges
        if self.cfg.ordinary_motion > 0 and rng.random() < self.cfg.ordinary_motion:  # no draw at 0: earlier runs' pairs kept
            ranges = ordinary(ranges)
        if self.cfg.small_layers > 0 and rng.random() < self.cfg.small_layers:  # no draw at 0, as above
            ranges = small_layers(ranges)
        if rng.random() < self.cfg.small_motion:
            ranges = shrink(ranges, float(rng.uniform(0.0, SMALL_MOTION_MAX)))
        return render_pair(rng, background, layers, self.size, replace(ranges, max_layers=n_layers))

    def __getitem__(self, n: int) -> dict:
        return pair_to_item(self.render(n), n)


class MixedDataset(Dataset):
    """Real video pairs and synthetic pairs, chosen per global batch.

    Args:
        real: the video pair dataset (items without ``flow``).
        synthetic: the synthetic dataset (items with ``flow``).
        ratio: probability that a global batch is synthetic.
        span: samples per global batch (``batch_size * world``): sample ``n`` is in batch ``n // span``.
        seed: run seed.
    """

    def __init__(self, real: Optional[PairDataset], synthetic: SyntheticDataset, ratio: float, span: int, seed: int) -> None:
        if not 0.0 <= ratio <= 1.0:
            raise ValueError(f"synthetic.ratio {ratio} must be in [0, 1]")
        if real is None and ratio < 1.0:
            raise ValueError("synthetic.ratio < 1 needs real training clips")
        self.real, self.synthetic, self.ratio, self.span, self.seed = real, synthetic, ratio, int(span), int(seed)

    def __len__(self) -> int:
        return len(self.synthetic)

    def is_synthetic(self, n: int) -> bool:
        """Whether sample ``n``'s batch is synthetic."""
        t = int(n) // self.span
        return bool(np.random.default_rng([self.seed, stable_hash("mix"), t]).random() < self.ratio)

    def __getitem__(self, n: int) -> dict:
        return self.synthetic[n] if self.is_synthetic(n) else self.real[n]


def training_dataset(clips: Sequence[Clip], data: DataConfig, syn: SyntheticConfig, seed: int, world: int) -> Dataset:
    """The dataset a run trains on: video pairs, or their mixture with synthetic pairs."""
    real = PairDataset(clips, data, seed) if clips and syn.ratio < 1.0 else None
    if syn.ratio <= 0.0:
        if real is None:
            raise ValueError("no training clips; set data.videos / data.frame_dirs")
        return real
    photos = PhotoCollection(syn.photo_dirs, exclude=syn.exclude) if syn.photo_dirs else None
    train_ids = photos.split(syn.holdout_every)[0] if photos is not None else []
    synthetic = SyntheticDataset(photos, train_ids, clips, syn, data.crop_size, seed)
    return MixedDataset(real, synthetic, syn.ratio, data.batch_size * world, seed)


def validation_pairs(photos: PhotoCollection, syn: SyntheticConfig, size: Sequence[int], n: int = 24,
                     seed: int = 0, ranges: Optional[MotionRanges] = None) -> list[SyntheticPair]:
    """``n`` synthetic pairs rendered from the *held-out* photos only (the model-selection set)."""
    held = photos.split(syn.holdout_every)[1]
    if not held:
        raise ValueError("no held-out photos: set synthetic.holdout_every > 0 and give enough photos")
    ds = SyntheticDataset(photos, held, [], replace(syn, small_motion=0.0), size, seed=seed + 7919)
    if ranges is not None:
        ds.ranges = ranges
    return [ds.render(i) for i in range(n)]

"""Fill the feature / segment cache of a dataset ahead of training (``doduo train cache``).

Needs ``data.crops_per_frame > 0`` (the crops of a frame repeat) and ``data.cache_dir``. Every used
frame x each of its crops gets its tokens, and the built-in segments when the source segments are
not read from PNGs, so training then never runs the frozen backbone.
"""
from __future__ import annotations

import numpy as np
import torch
from tqdm import tqdm

from ..io import normalize
from .cache import FeatureCache, weights_hash
from .config import TrainConfig
from .data import Crop, PairDataset, frame_key, stable_hash
from .features import SemanticProvider
from .segment import FeatureSegmenter
from .media import Clip


def cached_crops(ds: PairDataset) -> list[tuple[int, int, Crop]]:
    """Every ``(clip, frame, crop)`` training can ask for (fixed crops only)."""
    cfg = ds.cfg
    if cfg.crops_per_frame <= 0:
        raise ValueError("precomputing needs data.crops_per_frame > 0 (random crops never repeat)")
    (bh, bw), (ch, cw) = cfg.base_size, cfg.crop_size
    items = []
    for c, clip in enumerate(ds.clips):
        for f in range(0, ds.n_frames[c], max(1, cfg.frame_stride)):
            for j in range(cfg.crops_per_frame):
                rng = np.random.default_rng([ds.seed, stable_hash(clip.name), f, j])
                items.append((c, f, Crop((bh, bw), int(rng.integers(bh - ch + 1)), int(rng.integers(bw - cw + 1)), ch, cw)))
    return items


def precompute_cache(cfg: TrainConfig, backbone: torch.nn.Module, clips: list[Clip], batch: int = 4,
                     segments: bool = True, progress: bool = True) -> dict[str, int]:
    """Compute and store tokens (and built-in segments) for every cached crop; returns counts."""
    if not cfg.data.cache_dir:
        raise ValueError("set data.cache_dir to precompute features")
    ds = PairDataset(clips, cfg.data, cfg.seed)
    cache = FeatureCache(cfg.data.cache_dir, cfg.model.backbone, weights_hash(backbone))
    seg = FeatureSegmenter(clusters=cfg.data.kmeans_clusters, max_segments=cfg.data.max_segments, seed=cfg.seed)
    provider = SemanticProvider(backbone, cache, seg)
    items = cached_crops(ds)
    want_seg = segments and cfg.loss.visible == "topk" and ds.segments(*items[0]) is None if items else False
    bar = tqdm(total=len(items), desc="cache", disable=not progress)
    for i in range(0, len(items), batch):
        chunk = items[i:i + batch]
        imgs = torch.stack([torch.from_numpy(ds.crop_frame(c, f, cr)).permute(2, 0, 1).float() / 255.0 for c, f, cr in chunk])
        keys = [frame_key(ds.clips[c], f, cr) for c, f, cr in chunk]
        tokens, entries = provider.tokens(keys, normalize(imgs))
        if want_seg:
            provider.segments(keys, imgs, tokens, entries)
        bar.update(len(chunk))
    bar.close()
    return {"entries": len(items), "computed": provider.misses, "reused": provider.hits}

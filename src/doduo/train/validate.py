"""Model selection without benchmark data: pairs with exact flow rendered from held-out photos.

The selection set (:func:`selection_pairs`: synthetic motion and pure shifts rendered from photos that
training never sees) is what models, refinements and working sizes are chosen on; the real benchmarks
(``doduo eval``) stay untouched.
"""
from __future__ import annotations

from typing import Optional, Sequence

import numpy as np
import torch

from .synthetic import MotionRanges


# The model-selection rule, fixed before any benchmark is looked at (docs/training.md, "Model selection").
SELECTION_PHOTO_DIRS = ("/usr/share/backgrounds", "/usr/share/wallpapers")
SELECTION_HOLDOUT_EVERY = 10
SELECTION_SIZE = (192, 256)
SELECTION_PAIRS = 24
# the sizes users give (issue 22's extension of the rule): (H, W) -> synthetic pairs per size (shifts: half)
USER_SIZES = {(480, 640): 8, (720, 1280): 8, (1080, 1920): 8}
SHIFT_RANGES = MotionRanges(max_rotation=0.0, scale=(1.0, 1.0), perspective=0.0, nonrigid=0.0, max_layers=0,
                            photometric=False, max_shift=0.1)  # pure translations up to 10 % of the side


# small objects moving far on a nearly still background (what the peg insertion needs; docs/training.md, "A long
# distillation run"): one layer of 10-18 % of the side, moved by up to 35 % of the side, turned by up to 20 degrees
SMALL_OBJECT_RANGES = MotionRanges(max_shift=0.02, max_rotation=2.0, scale=(0.95, 1.05), perspective=0.01, nonrigid=0.0,
                                   max_layers=1, layer_shift=0.35, layer_rotation=20.0, layer_size=(0.1, 0.18))
SMALL_OBJECT_SIZE = (256, 256)


def pair_epe(model, src: np.ndarray, dst: np.ndarray, flow: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """End-point errors (px) of ``model.flow(src, dst)`` against ``flow`` [H, W, 2] at ``valid`` pixels."""
    pred = model.flow(src, dst)[0].float().cpu().numpy().transpose(1, 2, 0)  # [H, W, 2]
    return np.linalg.norm(pred - flow, axis=-1)[valid]


def selection_pairs(photo_dirs: Sequence[str] = SELECTION_PHOTO_DIRS, n: int = SELECTION_PAIRS,
                    holdout_every: int = SELECTION_HOLDOUT_EVERY, size: tuple[int, int] = SELECTION_SIZE) -> dict[str, list]:
    """The selection set: ``n`` synthetic pairs and ``n // 2`` pure shifts rendered from the *held-out* photos.

    The held-out photos (every ``holdout_every``-th of the collection, sorted by path) are never trained
    on (``synthetic.holdout_every`` uses the same split). Deterministic: render once, score many models.
    """
    from .config import SyntheticConfig
    from .media import PhotoCollection
    from .synthetic_data import validation_pairs

    photos = PhotoCollection(list(photo_dirs))
    syn = SyntheticConfig(photo_dirs=list(photo_dirs), holdout_every=holdout_every)
    return {"synthetic": validation_pairs(photos, syn, size, n=n),
            "shift": validation_pairs(photos, syn, size, n=n // 2, ranges=SHIFT_RANGES)}


def small_object_pairs(photo_dirs: Sequence[str] = SELECTION_PHOTO_DIRS, n: int = 24,
                       holdout_every: int = SELECTION_HOLDOUT_EVERY, size: tuple[int, int] = SMALL_OBJECT_SIZE) -> list:
    """``n`` pairs of :data:`SMALL_OBJECT_RANGES` from the held-out photos, each with its object in view in both
    frames (at least 200 of its source pixels valid); the pairs without a drawn layer are skipped."""
    from .config import SyntheticConfig
    from .media import PhotoCollection
    from .synthetic_data import validation_pairs

    photos = PhotoCollection(list(photo_dirs))
    syn = SyntheticConfig(photo_dirs=list(photo_dirs), holdout_every=holdout_every)
    out: list = []
    drawn = 0
    while len(out) < n:
        batch = validation_pairs(photos, syn, size, n=drawn + 4 * n, ranges=SMALL_OBJECT_RANGES)[drawn:]
        drawn += len(batch)
        out += [p for p in batch if ((p.surface > 0) & p.valid).sum() >= 200][:n - len(out)]
        if drawn > 40 * n:
            raise ValueError(f"only {len(out)} of {n} small-object pairs keep their object in view")
    return out


@torch.no_grad()
def small_object_scores(model, pairs: Optional[list] = None) -> dict[str, float]:
    """End-point errors on the object's pixels only (valid, ``surface > 0``) of :func:`small_object_pairs`:
    ``object_epe`` (px, mean over pixels) and ``object_within_8`` (share within 8 px)."""
    pairs = pairs if pairs is not None else small_object_pairs()
    errs = np.concatenate([pair_epe(model, p.src, p.dst, p.flow, p.valid & (p.surface > 0)) for p in pairs])
    return {"object_epe": float(errs.mean()), "object_within_8": float((errs < 8).mean()), "pixels": int(errs.size)}


def user_size_pairs(sizes: Optional[dict] = None, photo_dirs: Sequence[str] = SELECTION_PHOTO_DIRS) -> dict[tuple[int, int], dict[str, list]]:
    """The selection set at the sizes users give (:data:`USER_SIZES`), keyed by (H, W): the same held-out
    photos and generator as :func:`selection_pairs`, ``n`` synthetic pairs and ``n // 2`` shifts per size."""
    sizes = USER_SIZES if sizes is None else sizes
    return {tuple(size): selection_pairs(photo_dirs, n=n, size=tuple(size)) for size, n in sizes.items()}


@torch.no_grad()
def selection_scores(model, pairs: Optional[dict[str, list]] = None) -> dict[str, float]:
    """The selection rule's figures on :func:`selection_pairs` (rendered here unless given).

    ``score`` = mean of the synthetic and the shift mean EPE (px); lower is better.
    """
    pairs = pairs if pairs is not None else selection_pairs()
    e_syn = np.concatenate([pair_epe(model, p.src, p.dst, p.flow, p.valid) for p in pairs["synthetic"]])
    e_shift = np.concatenate([pair_epe(model, p.src, p.dst, p.flow, p.valid) for p in pairs["shift"]])
    out = {"synthetic_epe": float(e_syn.mean()), "synthetic_within_1": float((e_syn < 1).mean()),
           "shift_epe": float(e_shift.mean()), "shift_within_1": float((e_shift < 1).mean())}
    out["score"] = 0.5 * (out["synthetic_epe"] + out["shift_epe"])
    return out

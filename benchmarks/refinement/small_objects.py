"""Can the refinement keep a small object's large displacement? The shipped default with variants of its DIS stage,
on the small-object set and the selection set (held-out photos only; docs/training.md, "Distillation with small
objects"). The variants replace the DIS stage, guard it with the network's own peak matching probability, or
add a second DIS pass from a finer coarsest scale (``--only "two scales"``).
Measured after both distillation runs lost small objects as shipped while their networks alone gained;
for information, nothing here is shipped. Usage:

    python benchmarks/refinement/small_objects.py [--json OUT.json] [--pairs 24] [--selection-pairs N]
"""
from __future__ import annotations

import argparse
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

import cv2
import numpy as np
import torch

from doduo.io import to_gray_u8
from doduo.loading import load_as_default
from doduo.pretrained import bundled_weights
from doduo.refine import DIS_PRESETS, DISRefiner, refine_result
from doduo.train.validate import selection_pairs, selection_scores, small_object_pairs, small_object_scores


@dataclass(frozen=True)
class CoarsestScale:
    """The shipped DIS stage started from the initial flow at pyramid level ``level`` (OpenCV's own: 3 at 256 px)."""

    level: int
    base: DISRefiner = DISRefiner()

    def __call__(self, src: np.ndarray, dst: np.ndarray, flow: np.ndarray) -> np.ndarray:
        dis = cv2.DISOpticalFlow_create(DIS_PRESETS[self.base.preset])
        dis.setVariationalRefinementIterations(self.base.variational_iterations)
        dis.setCoarsestScale(self.level)
        return dis.calc(src, dst, np.array(flow, dtype=np.float32, order="C"))


def patch_error(src: np.ndarray, dst: np.ndarray, flow: np.ndarray, k: int, zero_mean: bool) -> np.ndarray:
    """Mean absolute grey difference [H, W] over k x k patches between ``src`` and ``dst`` warped back by ``flow``
    [H, W, 2] (255 where the target is outside); ``zero_mean`` removes each patch's mean first."""
    h, w = src.shape
    xs, ys = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    mx, my = xs + flow[..., 0], ys + flow[..., 1]
    warped = cv2.remap(dst.astype(np.float32), mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    s = src.astype(np.float32)
    if zero_mean:
        warped, s = warped - cv2.boxFilter(warped, -1, (k, k)), s - cv2.boxFilter(s, -1, (k, k))
    err = cv2.boxFilter(np.abs(warped - s), -1, (k, k))
    err[(mx < 0) | (mx > w - 1) | (my < 0) | (my > h - 1)] = 255.0
    return err


def prefer(src: np.ndarray, dst: np.ndarray, default: np.ndarray, other: np.ndarray, k: int, zero_mean: bool,
           margin: float, dist: float) -> np.ndarray:
    """Flow ``default`` [H, W, 2], with ``other`` [H, W, 2] at the pixels where the two differ by more than ``dist``
    px and ``other``'s k x k patch error (:func:`patch_error`) is lower by more than ``margin`` grey levels."""
    better = patch_error(src, dst, other, k, zero_mean) + margin < patch_error(src, dst, default, k, zero_mean)
    take = better & (np.linalg.norm(other - default, axis=-1) > dist)  # [H, W]
    out = default.copy()
    out[take] = other[take]
    return out


@dataclass(frozen=True)
class Guarded:
    """The shipped DIS stage, with the network's flow kept at pixels where the refinement moved it more than ``dist``
    px and made the k x k patch error worse by more than ``margin`` grey levels."""

    k: int = 9
    margin: float = 2.0
    dist: float = 3.0
    zero_mean: bool = False
    base: DISRefiner = DISRefiner()

    def __call__(self, src: np.ndarray, dst: np.ndarray, flow: np.ndarray) -> np.ndarray:
        return prefer(src, dst, self.base(src, dst, flow), flow, self.k, self.zero_mean, self.margin, self.dist)


@dataclass(frozen=True)
class TwoScales:
    """The shipped DIS stage and DIS from the finer coarsest scale ``level``, both started from the network's flow;
    per pixel the finer one where the two differ by more than ``dist`` px and its k x k patch error is lower by
    more than ``margin`` grey levels (two pixel-precise hypotheses compared, not the network's coarse flow)."""

    level: int = 1
    k: int = 9
    margin: float = 2.0
    dist: float = 3.0
    zero_mean: bool = True
    base: DISRefiner = DISRefiner()

    def __call__(self, src: np.ndarray, dst: np.ndarray, flow: np.ndarray) -> np.ndarray:
        coarse, fine = self.base(src, dst, flow), CoarsestScale(self.level, self.base)(src, dst, flow)
        return prefer(src, dst, coarse, fine, self.k, self.zero_mean, self.margin, self.dist)


def peak_guard(model, min_peak: float, dist: float = 8.0, margin: Optional[float] = None) -> None:
    """Give ``model``'s stage the network's own cue: keep the network's flow at pixels where DIS moved it more than
    ``dist`` px and the network's peak matching probability (its 1/8 cell's) exceeds ``min_peak``; with ``margin``,
    only where the network's zero-mean 9x9 patch error is also lower than the refined one's by that much."""
    def staged(res, a, b, hw):  # the stage of doduo.interface.CorrespondenceModel._staged, guarded
        net = res.flow.clone()  # [B, 2, H, W] stage pixels
        peak = torch.nn.functional.interpolate(res.peak_probability[:, None].float(), size=net.shape[-2:], mode="nearest")[:, 0]
        res = refine_result(model.refiner, res, a, b)
        keep = ((res.flow - net).norm(dim=1) > dist) & (peak > min_peak)  # [B, H, W]
        if margin is not None:
            for i, (ga, gb) in enumerate(zip(to_gray_u8(a), to_gray_u8(b))):
                fn, fr = (f[i].permute(1, 2, 0).numpy() for f in (net, res.flow))
                keep[i] &= torch.from_numpy(patch_error(ga, gb, fn, 9, True) + margin < patch_error(ga, gb, fr, 9, True))
        res.flow = torch.where(keep[:, None], net, res.flow)
        return model._rescale(res, hw, tuple(a.shape[-2:]))

    model._staged = staged


def refiner(r) -> Callable:
    """A variant that replaces the model's DIS stage by ``r``."""
    return lambda model: setattr(model, "refiner", r)


VARIANTS: dict[str, Optional[Callable]] = {
    "shipped (DIS medium, OpenCV's coarsest scale)": None,
    "coarsest scale 2": refiner(CoarsestScale(2)),
    "coarsest scale 1": refiner(CoarsestScale(1)),
    "guard: 9x9 patches, margin 2, moved > 3 px": refiner(Guarded()),
    "guard: zero-mean 9x9 patches, margin 2": refiner(Guarded(zero_mean=True)),
    "guard: zero-mean 15x15 patches, margin 2": refiner(Guarded(k=15, zero_mean=True)),
    "guard: zero-mean 9x9 patches, margin 5": refiner(Guarded(margin=5.0, zero_mean=True)),
    "peak guard: peak > 0.3, moved > 8 px": lambda m: peak_guard(m, 0.3),
    "peak guard: peak > 0.5, moved > 8 px": lambda m: peak_guard(m, 0.5),
    "peak guard: peak > 0.7, moved > 8 px": lambda m: peak_guard(m, 0.7),
    "peak guard: peak > 0.5, moved > 16 px": lambda m: peak_guard(m, 0.5, dist=16.0),
    "peak guard: peak > 0.5, moved > 8 px, zero-mean patches better": lambda m: peak_guard(m, 0.5, margin=0.0),
    "peak guard: peak > 0.7, moved > 8 px, zero-mean patches better by 2": lambda m: peak_guard(m, 0.7, margin=2.0),
    "two scales: coarsest 1 where its zero-mean 9x9 patches are better by 2": refiner(TwoScales()),
    "two scales: coarsest 1 where its zero-mean 9x9 patches are better by 5": refiner(TwoScales(margin=5.0)),
    "two scales: coarsest 1 where its 9x9 patches are better by 2": refiner(TwoScales(zero_mean=False)),
    "two scales: coarsest 2 where its zero-mean 9x9 patches are better by 2": refiner(TwoScales(level=2)),
    "two scales: coarsest 1 where its zero-mean 15x15 patches are better by 2": refiner(TwoScales(k=15)),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--pairs", type=int, default=24, help="small-object pairs (default 24; the selection set as the rule's)")
    ap.add_argument("--selection-pairs", type=int, default=None, help="selection pairs (default: the rule's)")
    ap.add_argument("--only", action="append", help="run only the variants whose name contains this (repeatable)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    small = small_object_pairs(n=args.pairs)
    sel = selection_pairs() if args.selection_pairs is None else selection_pairs(n=args.selection_pairs)
    out = {}
    for name, apply in VARIANTS.items():
        if args.only and not any(o in name for o in args.only):
            continue
        start = time.perf_counter()
        model = load_as_default(str(bundled_weights()))
        if apply is not None:
            apply(model)
        so, ss = small_object_scores(model, small), selection_scores(model, sel)
        out[name] = {"small_objects": so, "selection": ss}
        print(f"{name}: small-object EPE {so['object_epe']:.2f} px ({100 * so['object_within_8']:.1f} % within 8 px); "
              f"selection score {ss['score']:.3f} px (synthetic {ss['synthetic_epe']:.3f}, shift {ss['shift_epe']:.3f}) "
              f"({time.perf_counter() - start:.0f} s)", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

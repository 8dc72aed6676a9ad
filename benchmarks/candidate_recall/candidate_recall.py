"""How often the semantic candidate set contains the true match (the ceiling the prior sets on accuracy).

On the model-selection pairs (held-out photos only, never a benchmark), for each valid source cell of
the 1/8 grid: is any kept candidate target cell within 1 cell (Chebyshev) of the true target? Printed
per motion kind and candidate ratio; raw results beside this script (results.json).

Besides the prior as the network uses it ("as is"), ``--rotated-target`` scores a widened offer: the
target's tokens also computed on the target rotated by 90, 180 and 270 degrees (each mapped back to the
target's own grid, an exact permutation of cells), every cell's similarity the best of the four.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/candidate_recall/candidate_recall.py --json benchmarks/candidate_recall/results.json
"""
from __future__ import annotations

import argparse
import json

import numpy as np
import torch
import torch.nn.functional as F

from doduo.backbones import build_backbone
from doduo.io import normalize
from doduo.models.matching import row_threshold
from doduo.train.config import SyntheticConfig
from doduo.train.media import PhotoCollection
from doduo.train.synthetic import MotionRanges, flow_at_cells
from doduo.train.synthetic_data import validation_pairs
from doduo.train.validate import SELECTION_HOLDOUT_EVERY, SELECTION_PHOTO_DIRS, SELECTION_SIZE, SHIFT_RANGES

_RIGID = dict(max_layers=0, photometric=False, nonrigid=0.0, perspective=0.0, max_shift=0.1)
KINDS = {
    "shift": SHIFT_RANGES,
    "homography": MotionRanges(max_layers=0, photometric=False, nonrigid=0.0),
    "homography + lighting": MotionRanges(max_layers=0, nonrigid=0.0),
    "full generator (layers, non-rigid, lighting)": MotionRanges(),
    # whole-frame rotations (uniform in +-max) and zooms (log-uniform), issue 23
    "rotation <= 30 deg": MotionRanges(max_rotation=30.0, scale=(1.0, 1.0), **_RIGID),
    "rotation <= 60 deg": MotionRanges(max_rotation=60.0, scale=(1.0, 1.0), **_RIGID),
    "rotation <= 90 deg": MotionRanges(max_rotation=90.0, scale=(1.0, 1.0), **_RIGID),
    "rotation <= 180 deg": MotionRanges(max_rotation=180.0, scale=(1.0, 1.0), **_RIGID),
    "zoom x0.5-2": MotionRanges(max_rotation=0.0, scale=(0.5, 2.0), **_RIGID),
    "rotation <= 60 deg, zoom x0.7-1.4, lighting": MotionRanges(max_rotation=60.0, scale=(0.7, 1.4), max_layers=0,
                                                                nonrigid=0.0, perspective=0.0, max_shift=0.1),
}


def rotated_target_tokens(bb, x: torch.Tensor, grid: tuple[int, int]) -> torch.Tensor:
    """Tokens [4, h*w, C] of image ``x`` [1, 3, H, W] computed at 0, 90, 180, 270 degrees, each on x's own grid."""
    out = []
    for k in range(4):
        r = torch.rot90(x, k, dims=(2, 3))  # [1, 3, H', W']
        g = grid if k % 2 == 0 else grid[::-1]
        t = bb.forward_grid(r, g)[0].T.reshape(-1, *g)  # [C, g0, g1] on the rotated grid
        out.append(torch.rot90(t, -k, dims=(1, 2)).reshape(t.shape[0], -1).T)  # back on x's grid: [h*w, C]
    return torch.stack(out)


def recall_rotated(src_tokens: torch.Tensor, dst_tokens: torch.Tensor, pair, ratio: float, grid: tuple[int, int]) -> tuple[int, int]:
    """:func:`recall` with each similarity the best over the target's four rotations (``dst_tokens`` [4, h*w, C])."""
    a = F.normalize(src_tokens, dim=-1)  # [N, C]
    aff = torch.stack([a @ F.normalize(t, dim=-1).T for t in dst_tokens]).amax(0)  # [N, N]
    return _recall_from(aff, pair, ratio, grid)


def recall(tokens: torch.Tensor, pair, ratio: float, grid: tuple[int, int]) -> tuple[int, int]:
    """(cells with a candidate within 1 cell of the truth, valid cells) for one pair's tokens [2, h*w, C]."""
    a, b = F.normalize(tokens[0], dim=-1), F.normalize(tokens[1], dim=-1)
    return _recall_from(a @ b.T, pair, ratio, grid)


def _recall_from(aff: torch.Tensor, pair, ratio: float, grid: tuple[int, int]) -> tuple[int, int]:
    """(hits, valid cells) of the candidate sets that affinities ``aff`` [N, N] give at ``ratio``."""
    h, w = grid
    thr, vals, idx = row_threshold(aff[None], 1.0 - ratio)  # [1, N, 1], [1, N, K]
    keep, idx = (vals >= thr)[0].numpy(), idx[0].numpy()  # [N, K]
    cells, ok = flow_at_cells(pair.flow, pair.valid)  # [h, w, 2] grid cells
    gy, gx = np.mgrid[0:h, 0:w]
    tx, ty = (gx + cells[..., 0]).ravel(), (gy + cells[..., 1]).ravel()
    cx, cy = idx % w, idx // w  # [N, K]
    d = np.maximum(np.abs(cx - tx[:, None]), np.abs(cy - ty[:, None]))  # [N, K]
    d = np.where(keep, d, np.inf).min(1)  # [N] nearest kept candidate
    sel = ok.ravel()
    return int((d[sel] <= 1).sum()), int(sel.sum())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pairs", type=int, default=12)
    ap.add_argument("--ratios", type=float, nargs="+", default=[0.01, 0.02, 0.05, 0.1, 0.2])
    ap.add_argument("--backbone", default="dinov2_vits14")
    ap.add_argument("--kinds", nargs="+", default=list(KINDS), choices=list(KINDS), metavar="KIND",
                    help="motion kinds to score (default: all)")
    ap.add_argument("--rotated-target", action="store_true",
                    help="also score the widened offer (the target's tokens at four rotations, best similarity)")
    ap.add_argument("--json")
    args = ap.parse_args()
    photos = PhotoCollection(list(SELECTION_PHOTO_DIRS))
    syn = SyntheticConfig(photo_dirs=list(SELECTION_PHOTO_DIRS), holdout_every=SELECTION_HOLDOUT_EVERY)
    bb = build_backbone(args.backbone)
    grid = (SELECTION_SIZE[0] // 8, SELECTION_SIZE[1] // 8)
    out: dict = {"backbone": args.backbone, "size": list(SELECTION_SIZE), "pairs": args.pairs, "recall_within_1_cell": {}}
    if args.rotated_target:
        out["recall_within_1_cell_rotated_target"] = {}
    for name in args.kinds:
        pairs = validation_pairs(photos, syn, SELECTION_SIZE, n=args.pairs, ranges=KINDS[name])
        toks, rot = [], []
        for p in pairs:
            x = normalize(torch.from_numpy(np.stack([p.src, p.dst])).permute(0, 3, 1, 2).float() / 255.0)  # [2, 3, H, W]
            with torch.no_grad():
                toks.append(bb.forward_grid(x, grid))
                if args.rotated_target:
                    rot.append(rotated_target_tokens(bb, x[1:], grid))
        variants = {"recall_within_1_cell": lambda p, t, i, r: recall(t, p, r, grid)}
        if args.rotated_target:
            variants["recall_within_1_cell_rotated_target"] = lambda p, t, i, r: recall_rotated(t[0], rot[i], p, r, grid)
        for key, score in variants.items():
            row = {}
            for r in args.ratios:
                hit = tot = 0
                for i, (p, t) in enumerate(zip(pairs, toks)):
                    a, b = score(p, t, i, r)
                    hit, tot = hit + a, tot + b
                row[f"{r:g}"] = hit / max(tot, 1)
            out[key][name] = row
            label = name if key == "recall_within_1_cell" else "  + target at 4 rotations"
            print(f"{label:48s} " + "  ".join(f"{k}: {v:.2f}" for k, v in row.items()), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()

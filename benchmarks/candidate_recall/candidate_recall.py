"""How often the semantic candidate set contains the true match (the ceiling the prior sets on accuracy).

On the model-selection pairs (held-out photos only, never a benchmark), for each valid source cell of
the 1/8 grid: is any kept candidate target cell within 1 cell (Chebyshev) of the true target? Printed
per motion kind and candidate ratio; raw results beside this script (results.json).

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

KINDS = {
    "shift": SHIFT_RANGES,
    "homography": MotionRanges(max_layers=0, photometric=False, nonrigid=0.0),
    "homography + lighting": MotionRanges(max_layers=0, nonrigid=0.0),
    "full generator (layers, non-rigid, lighting)": MotionRanges(),
}


def recall(tokens: torch.Tensor, pair, ratio: float, grid: tuple[int, int]) -> tuple[int, int]:
    """(cells with a candidate within 1 cell of the truth, valid cells) for one pair's tokens [2, h*w, C]."""
    h, w = grid
    a, b = F.normalize(tokens[0], dim=-1), F.normalize(tokens[1], dim=-1)
    thr, vals, idx = row_threshold((a @ b.T)[None], 1.0 - ratio)  # [1, N, 1], [1, N, K]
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
    ap.add_argument("--json")
    args = ap.parse_args()
    photos = PhotoCollection(list(SELECTION_PHOTO_DIRS))
    syn = SyntheticConfig(photo_dirs=list(SELECTION_PHOTO_DIRS), holdout_every=SELECTION_HOLDOUT_EVERY)
    bb = build_backbone(args.backbone)
    grid = (SELECTION_SIZE[0] // 8, SELECTION_SIZE[1] // 8)
    out: dict = {"backbone": args.backbone, "size": list(SELECTION_SIZE), "pairs": args.pairs, "recall_within_1_cell": {}}
    for name, ranges in KINDS.items():
        pairs = validation_pairs(photos, syn, SELECTION_SIZE, n=args.pairs, ranges=ranges)
        toks = []
        for p in pairs:
            x = torch.from_numpy(np.stack([p.src, p.dst])).permute(0, 3, 1, 2).float() / 255.0  # [2, 3, H, W]
            with torch.no_grad():
                toks.append(bb.forward_grid(normalize(x), grid))
        row = {}
        for r in args.ratios:
            hit = tot = 0
            for p, t in zip(pairs, toks):
                a, b = recall(t, p, r, grid)
                hit, tot = hit + a, tot + b
            row[f"{r:g}"] = hit / max(tot, 1)
        out["recall_within_1_cell"][name] = row
        print(f"{name:48s} " + "  ".join(f"{k}: {v:.2f}" for k, v in row.items()), flush=True)
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)


if __name__ == "__main__":
    main()

"""A held-out check: Middlebury 2006 *Aloe* (opencv-doc's aloeL.jpg / aloeR.jpg / aloeGT.png), never used
for training, model selection or any setting of this project; run once, after the choices were made.

The ground truth is the left view's disparity in full-size pixels (0 = unknown; warping the right view by
it brings it onto the left at a mean gray error of 7.8 against 33.1 for zero flow). Left pixel (x, y) is
right (x - d, y). Scored as Motorcycle (doduo.eval.stereo): the pair runs at a working size, the flow is
brought back to 1110 x 1282 and errors are measured in original pixels on every known pixel whose match
lies inside the right image. Usage: python benchmarks/heldout/aloe.py [--size H W] [--methods ...]
"""
from __future__ import annotations

import argparse
import json

import cv2
import numpy as np
import torch

import doduo
from doduo.eval.stereo import evaluate_motorcycle

DATA = "/usr/share/doc/opencv-doc/examples/data/"


def load_aloe() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Left, right uint8 RGB [1110, 1282, 3] and disparity float [1110, 1282] (``inf`` = unknown)."""
    left = cv2.cvtColor(cv2.imread(DATA + "aloeL.jpg"), cv2.COLOR_BGR2RGB)
    right = cv2.cvtColor(cv2.imread(DATA + "aloeR.jpg"), cv2.COLOR_BGR2RGB)
    gt = cv2.imread(DATA + "aloeGT.png", cv2.IMREAD_UNCHANGED).astype(np.float64)
    return left, right, np.where(gt > 0, gt, np.inf)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=[384, 448], metavar=("H", "W"))
    ap.add_argument("--methods", nargs="+", default=["doduo", "doduo-network", "dis", "farneback"])
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    data = load_aloe()
    out = {}
    for name in args.methods:
        model = doduo.load("doduo", refine=None) if name == "doduo-network" else doduo.load(name)
        r = evaluate_motorcycle(model, tuple(args.size), data)
        out[name] = r
        print(f"{name}: EPE {r['epe']:.2f} px, within 1/2/4/8/16 px {100 * r['within_1']:.1f} / {100 * r['within_2']:.1f} / "
              f"{100 * r['within_4']:.1f} / {100 * r['within_8']:.1f} / {100 * r['within_16']:.1f} %, "
              f"delta_avg {100 * r['delta_avg']:.1f} ({r['n_points']} pixels, {r['seconds']:.1f} s)", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"size": args.size, "results": out}, f, indent=1)


if __name__ == "__main__":
    main()

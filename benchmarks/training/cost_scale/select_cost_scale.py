"""A sharper matching softmax on the selection set, the network alone (docs/training.md, "A sharper matching
softmax"; the rule written before this ran). The cost is multiplied by k before the masked softmax by scaling
both matching features by sqrt(k) (the candidate set comes from the semantic prior, so it is unchanged). One thread:

    OMP_NUM_THREADS=1 python benchmarks/training/cost_scale/select_cost_scale.py --json benchmarks/training/cost_scale/selection.json
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

import doduo
from doduo.train.validate import SELECTION_PAIRS, SELECTION_SIZE, selection_pairs, selection_scores

CANDIDATES = (1.0, 1.5, 2.0, 3.0, 4.0)  # k; 1: the paper's temperature 1/sqrt(C)


def scaled_matching(net, k: float) -> None:
    """Make ``net`` multiply its cost by ``k``: its matching features scaled by sqrt(k) (an instance attribute)."""
    plain = type(net).match_features.__get__(net)

    def match_features(f_src, f_dst, *rest, **kw):  # f_*: [B, C, h, w]
        return plain(f_src * k ** 0.5, f_dst * k ** 0.5, *rest, **kw)

    net.match_features = match_features


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--weights", default="doduo", help="weights file or model name (default: the shipped network)")
    ap.add_argument("--scales", type=float, nargs="+", default=list(CANDIDATES))
    ap.add_argument("--selection-pairs", type=int, default=SELECTION_PAIRS, help="the rule's: the default; fewer for smoke runs")
    ap.add_argument("--size", type=int, nargs=2, default=list(SELECTION_SIZE), metavar=("H", "W"), help="the rule's: the default")
    args = ap.parse_args()
    torch.set_num_threads(1)
    sel = selection_pairs(n=args.selection_pairs, size=tuple(args.size))
    res = {}
    model = doduo.load(args.weights, refine=None)  # an inference setting: one model serves every k
    for k in args.scales:
        start = time.time()
        scaled_matching(model.net, k)  # wraps the class's method, so each k replaces the last
        res[str(k)] = selection_scores(model, sel)
        print(k, {n: round(v, 4) for n, v in res[str(k)].items()}, f"{time.time() - start:.0f}s", flush=True)
    Path(args.json).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()

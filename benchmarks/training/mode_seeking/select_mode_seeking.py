"""Mode seeking's candidates on the selection set, the network alone (docs/training.md, "Mode seeking on the cost
volume"; the rule written before this ran). One thread, about 80 s a candidate:

    OMP_NUM_THREADS=1 python benchmarks/training/mode_seeking/select_mode_seeking.py --json benchmarks/training/mode_seeking/selection_network_alone.json
    OMP_NUM_THREADS=1 python benchmarks/training/mode_seeking/select_mode_seeking.py --extended \
        --json benchmarks/training/mode_seeking/selection_extended.json > benchmarks/training/mode_seeking/selection_extended.log
    OMP_NUM_THREADS=1 python benchmarks/training/mode_seeking/select_mode_seeking.py --candidates \
        --json benchmarks/training/mode_seeking/selection_candidates.json > benchmarks/training/mode_seeking/selection_candidates.log
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

import doduo
from doduo.train.validate import selection_pairs, selection_scores

CANDIDATES = (None, (1, 1), (1, 3), (2, 1), (2, 3), (3, 1), (3, 3))  # (radius, steps); None: the paper's flow
EXTENDED = ((3, 5), (3, 8), (4, 3), (4, 5), (4, 8), (6, 3), (6, 5), (6, 8))  # the rule's extension
ON_CANDIDATES = ((3, 3, "candidates"), (3, 8, "candidates"), (6, 3, "candidates"), (6, 8, "candidates"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--weights", default="doduo", help="weights file or model name (default: the shipped network)")
    ap.add_argument("--extended", action="store_true", help="the extension's candidates instead of the first six")
    ap.add_argument("--candidates", action="store_true", help="mean shift on the candidates' probabilities")
    ap.add_argument("--plain", action="store_true", help="only the paper's flow (e.g. of a training snapshot, --weights)")
    ap.add_argument("--selection-pairs", type=int, default=None, help="fewer pairs (smoke runs; the rule uses the default)")
    ap.add_argument("--size", type=int, nargs=2, default=None, metavar=("H", "W"), help="another size (smoke runs)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    sel = selection_pairs(**({"n": args.selection_pairs} if args.selection_pairs else {}),
                          **({"size": tuple(args.size)} if args.size else {}))
    res = {}
    chosen = (None,) if args.plain else ON_CANDIDATES if args.candidates else EXTENDED if args.extended else CANDIDATES
    model = doduo.load(args.weights, refine=None)  # an inference setting: one model serves every candidate
    for setting in chosen:
        start = time.time()
        model.net.mode_seeking = setting
        res[str(setting)] = selection_scores(model, sel)
        print(setting, {k: round(v, 4) for k, v in res[str(setting)].items()}, f"{time.time() - start:.0f}s", flush=True)
    Path(args.json).write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()

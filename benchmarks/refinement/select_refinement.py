"""Choose the refinement's settings by the fixed selection rule (docs/training.md, "Model selection").

Scores the shipped network alone, DIS alone and the network refined by DIS under several settings on
the selection set (synthetic motion and pure shifts rendered from held-out wallpapers; no benchmark
data); the lowest score is selected. Usage: python benchmarks/refinement/select_refinement.py --json OUT
"""
from __future__ import annotations

import argparse
import json
import time

import doduo
from doduo.refine import DISRefiner
from doduo.train.validate import selection_pairs, selection_scores

CANDIDATES = {  # name -> DISRefiner settings (None: the network alone)
    "network alone": None,
    "dis ultrafast": DISRefiner("ultrafast", variational_iterations=0),
    "dis fast": DISRefiner("fast", variational_iterations=5),
    "dis medium": DISRefiner("medium", variational_iterations=5),
    "dis medium, 10 variational iterations": DISRefiner("medium", variational_iterations=10),
    "dis medium, finest scale 0": DISRefiner("medium", variational_iterations=5, finest_scale=0),
    "dis medium, patch 12 stride 4": DISRefiner("medium", variational_iterations=5, patch_size=12, patch_stride=4),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--pairs", type=int, default=None, help="synthetic pairs of the selection set (default: the rule's)")
    ap.add_argument("--size", type=int, nargs=2, default=None, metavar=("H", "W"),
                    help="size of the selection pairs (default: the rule's); other values only for smoke checks")
    args = ap.parse_args()
    pairs = selection_pairs(**({"n": args.pairs} if args.pairs else {}), **({"size": tuple(args.size)} if args.size else {}))
    network = doduo.load(refine=None)  # one network; each candidate sets its refinement stage
    results = {"dis alone (reference, not a candidate)": selection_scores(doduo.load("dis"), pairs)}
    for name, refiner in CANDIDATES.items():
        start = time.perf_counter()
        network.refiner = refiner
        results[name] = {**selection_scores(network, pairs), "seconds": round(time.perf_counter() - start, 1)}
    for name, r in results.items():
        print(f"{name}: score {r['score']:.2f} px (synthetic EPE {r['synthetic_epe']:.2f}, within 1 px "
              f"{100 * r['synthetic_within_1']:.1f} %; shift EPE {r['shift_epe']:.2f}, within 1 px {100 * r['shift_within_1']:.1f} %)")
    best = min(CANDIDATES, key=lambda k: results[k]["score"])
    print(f"selected: {best}")
    with open(args.json, "w") as f:
        json.dump({"candidates": results, "selected": best}, f, indent=1)


if __name__ == "__main__":
    main()

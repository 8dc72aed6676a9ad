"""Small objects moving far: the flow of the object's pixels (``doduo.train.validate.small_object_pairs``: held-out
photos only, one textured layer of 10-18 % of the side moved by up to 35 % of it on a nearly still background),
for weights files as the default ships and as the network alone. Written after the distilled candidate failed
the peg insertion (docs/training.md, "A long distillation run"), to let a selection rule see that motion. Usage:

    python benchmarks/training/small_objects.py [WEIGHTS ...] [--pairs 24] [--json OUT.json]   # the shipped file always
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import doduo
from doduo.loading import load_as_default
from doduo.pretrained import bundled_weights
from doduo.train.validate import small_object_pairs, small_object_scores


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", nargs="*", help="candidate weights files (the shipped network is always scored)")
    ap.add_argument("--pairs", type=int, default=24)
    ap.add_argument("--json")
    args = ap.parse_args()
    pairs = small_object_pairs(n=args.pairs)
    out = {}
    for path in [str(bundled_weights()), *args.weights]:
        start = time.perf_counter()
        out[path] = {"as_shipped": small_object_scores(load_as_default(path), pairs),
                     "network_alone": small_object_scores(doduo.load(path), pairs)}
        r = out[path]
        print(f"{path}: as shipped object EPE {r['as_shipped']['object_epe']:.2f} px ({100 * r['as_shipped']['object_within_8']:.1f} % "
              f"within 8 px); network alone {r['network_alone']['object_epe']:.2f} px ({100 * r['network_alone']['object_within_8']:.1f} %) "
              f"({time.perf_counter() - start:.0f} s, {r['as_shipped']['pixels']} pixels)", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps({"pairs": args.pairs, "models": out}, indent=1))


if __name__ == "__main__":
    main()

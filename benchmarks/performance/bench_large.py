"""One pair at a large size: seconds and peak RSS (fp32 or bf16), without FLOP counting.

Run: ``.venv/bin/python benchmarks/performance/bench_large.py 1088 1920 [--bf16]``
"""
from __future__ import annotations

import argparse
import json
import resource
import time

import torch

from bench_inference import pair_images, recipe_net
from doduo.model import DoduoModel


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("h", type=int)
    ap.add_argument("w", type=int)
    ap.add_argument("--bf16", action="store_true")
    args = ap.parse_args()
    model = DoduoModel(recipe_net(), bf16=args.bf16)
    src, dst = pair_images(args.h, args.w)
    t = time.perf_counter()
    with torch.no_grad():
        flow = model.flow(src, dst)
    print(json.dumps({"size": f"{args.h}x{args.w}", "bf16": args.bf16, "seconds": time.perf_counter() - t,
                      "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                      "mean_flow": flow.mean((2, 3)).tolist()}))


if __name__ == "__main__":
    main()

"""The gate's cost on the speed benchmark's pairs: ``doduo.load().flow`` with the gated test-time rotations
(the default) and without (``test_rotations=1``, the previous default), and OpenCV DIS, alternated in one
process, best of ``--rounds``; prints each pair's gate confidence (the turns run below 0.1).

    python benchmarks/rotation/gate/cost_check.py --sizes 256x256 480x848 1080x1920 --threads 2
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "performance"))
from alternated import best_alternated  # noqa: E402
from bench_inference import pair_images  # noqa: E402

import doduo  # noqa: E402
from doduo.rotations import gate_confidence  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["480x848"])
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cv2.setNumThreads(args.threads)
    gated, plain = doduo.load(), doduo.load(test_rotations=1)
    for size in args.sizes:
        h, w = (int(v) for v in size.split("x"))
        src, dst = pair_images(h, w)
        ga, gb = cv2.cvtColor(src, cv2.COLOR_RGB2GRAY), cv2.cvtColor(dst, cv2.COLOR_RGB2GRAY)
        runs = {"default (gated rotations)": lambda: gated.flow(src, dst), "test_rotations=1": lambda: plain.flow(src, dst),
                "dis": lambda: cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(ga, gb, None)}
        for fn in runs.values():  # warm-up
            fn()
        best = best_alternated(runs, args.rounds)
        conf = float(gate_confidence(plain.predict(src, dst).confidence)[0])
        same = torch.equal(gated.flow(src, dst), plain.flow(src, dst))
        print(f"{size}: gate confidence {conf:.3f} ({'sure: no turn' if conf >= 0.1 else 'unsure: turns tried'}); "
              + ", ".join(f"{k} {v:.3f} s" for k, v in best.items())
              + f"; gated/plain {best['default (gated rotations)'] / best['test_rotations=1']:.2f}x, "
              f"gated/DIS {best['default (gated rotations)'] / best['dis']:.1f}x; same flow: {same}", flush=True)


if __name__ == "__main__":
    main()

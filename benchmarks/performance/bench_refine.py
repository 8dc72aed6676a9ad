"""Cost of the DIS refinement (``doduo.load(refine="dis")``) beside the network, per pair.

Times :class:`doduo.refine.DISRefiner` on a real photo pair (scikit-image's coffee, shifted by 8 px)
and the network's flow of the same pair, at each size; best of ``--repeat`` runs, 1 thread for both
(torch and OpenCV). Usage: python benchmarks/performance/bench_refine.py [--sizes 256x256 480x848]
"""
from __future__ import annotations

import argparse
import platform
import time

import cv2
import numpy as np
import torch
from skimage.data import coffee

import doduo
from doduo.refine import DISRefiner


def best_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", nargs="+", default=["256x256", "480x848"])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    network = doduo.load(refine=None, max_pixels=None)
    refiner = DISRefiner()
    print(f"machine: {platform.processor() or platform.machine()}, 1 thread, torch {torch.__version__}, OpenCV {cv2.__version__}")
    for size in args.sizes:
        h, w = (int(v) for v in size.split("x"))
        big = cv2.resize(coffee(), (w + 8, h), interpolation=cv2.INTER_AREA)
        src, dst = np.ascontiguousarray(big[:, 8:]), np.ascontiguousarray(big[:, :-8])
        flow = network.flow(src, dst)[0].permute(1, 2, 0).numpy()  # [H, W, 2]
        g1, g2 = (cv2.cvtColor(x, cv2.COLOR_RGB2GRAY) for x in (src, dst))
        t_net = best_time(lambda: network.flow(src, dst), args.repeat)
        t_ref = best_time(lambda: refiner(g1, g2, flow), args.repeat)
        print(f"{h}x{w}: network {1000 * t_net:.0f} ms, DIS refinement {1000 * t_ref:.1f} ms "
              f"({100 * t_ref / t_net:.1f} % of the network)", flush=True)


if __name__ == "__main__":
    main()

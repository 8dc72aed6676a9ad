"""Is ``torch.compile`` worth it for the default's network? Eager vs compiled (inductor) network pass at the
default's 480x848 working size (network 144x256, prior on the 1/16 grid), alternated, best round kept; and
the largest flow difference. Usage: python benchmarks/performance/compile_check.py [--threads 2] [--rounds 5]
"""
from __future__ import annotations

import argparse
import time

import torch

from alternated import best_alternated  # beside this script

import doduo
from doduo.io import normalize


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    net = doduo.load().net
    x = normalize(torch.rand(2, 3, 144, 256, generator=torch.Generator().manual_seed(0)))

    def eager():
        s = net.encode_image(x)
        return net.match_states(s.take(0, 1), s.take(1, 2), upsample=True).flow

    compiled_fn = torch.compile(eager)
    with torch.no_grad():
        t = time.perf_counter()
        ref, out = eager(), compiled_fn()
        print(f"first calls (compile included): {time.perf_counter() - t:.1f} s; "
              f"max |flow difference| {float((ref - out).abs().max()):.2e} px")
        best = best_alternated({"eager": eager, "compiled": compiled_fn}, args.rounds)
    print(f"network pass at 144x256, {args.threads} threads, best of {args.rounds}: eager {best['eager']:.3f} s, "
          f"compiled {best['compiled']:.3f} s ({best['eager'] / best['compiled']:.2f}x)")


if __name__ == "__main__":
    main()

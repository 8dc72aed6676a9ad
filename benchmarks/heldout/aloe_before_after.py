"""The held-out Aloe check (aloe.py) for the default before and after its network got its own working size,
side by side in one run. Usage: python benchmarks/heldout/aloe_before_after.py [--size H W] > benchmarks/heldout/aloe_before_after.log"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import doduo
from doduo.eval.stereo import evaluate_motorcycle

sys.path.insert(0, str(Path(__file__).resolve().parent))
from aloe import load_aloe  # noqa: E402

SIZE = (384, 448)  # aloe.py's working size
VARIANTS = (("before (max_side None, prior_stride 8)", {"max_side": None, "prior_stride": 8}), ("after (shipped)", {}))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, nargs=2, default=list(SIZE), metavar=("H", "W"),
                    help=f"working size of the pair (default aloe.py's {SIZE[0]} {SIZE[1]})")
    args = ap.parse_args()
    data = load_aloe()
    for label, opts in VARIANTS:
        r = evaluate_motorcycle(doduo.load(**opts), tuple(args.size), data)
        print(f"{label}: EPE {r['epe']:.2f} px, delta_avg {100 * r['delta_avg']:.1f}, within 1/8 px "
              f"{100 * r['within_1']:.1f} / {100 * r['within_8']:.1f} %", flush=True)


if __name__ == "__main__":
    main()

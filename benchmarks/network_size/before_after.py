"""Nothing lost: the project benchmarks of the default before and after its network got its own working size.

"before" is the previous default (``doduo.load(max_side=None, prior_stride=8)``: the network at the input
size under the pixel budget, the prior on the flow grid), "after" the shipped one (``doduo.load()``);
both refined by DIS. Runs the flow benchmarks (Castle-simu tracks, Middlebury Motorcycle, the relit stress
set: ``doduo eval flow``), the articulation benchmark (30 rendered MuJoCo pairs, as
``benchmarks/articulation/run.sh``) and the manipulation benchmark (10 episodes per task, as
``benchmarks/manipulation/run_doduo.sh``), each through its library function with those options.
Every result is written as it completes (``OUT/<benchmark>_<variant>.json``); a rerun skips what exists.

Usage: ``OMP_NUM_THREADS=1 python benchmarks/network_size/before_after.py [--only flow articulation manipulation]
[--variants after before] [--quick] [--out FOLDER]``
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from doduo.eval.resume import write_json_atomic

HERE = Path(__file__).resolve().parent
VARIANTS = {"after": {}, "before": {"max_side": None, "prior_stride": 8}}


def run_flow(options: dict, quick: bool = False) -> dict:
    """``doduo eval flow``'s benchmarks for the doduo variant of ``options`` (``quick``: their tiny versions)."""
    from doduo.eval.benchmarks import run_benchmarks

    return run_benchmarks(["doduo"], quick=quick, progress=False, options={"doduo": options})


def run_articulation(options: dict, quick: bool = False) -> dict:
    """The articulation benchmark (30 rendered pairs at 256 px; ``quick``: 2 pairs at 64 px)."""
    from doduo.articulation.benchmark import run_benchmark

    n, size = (2, 64) if quick else (30, 256)
    summaries, _ = run_benchmark(["doduo"], n=n, seed=0, size=size, options={"doduo": options})
    return {"summaries": summaries}


def run_manipulation(options: dict, quick: bool = False) -> dict:
    """The manipulation benchmark (10 episodes per task; ``quick``: 1 peg episode at 64 px)."""
    from doduo.manipulation.bench import TASKS, run_benchmark

    if quick:
        return run_benchmark(["doduo"], ["peg"], episodes=1, max_iters=1, size=64, options={"doduo": options})
    return run_benchmark(["doduo"], list(TASKS), episodes=10, options={"doduo": options})


RUNNERS = {"flow": run_flow, "articulation": run_articulation, "manipulation": run_manipulation}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", default=list(RUNNERS), choices=list(RUNNERS))
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=list(VARIANTS))
    ap.add_argument("--out", type=Path, default=HERE)
    ap.add_argument("--quick", action="store_true", help="tiny settings (smoke checks; not comparable with the full ones)")
    args = ap.parse_args()
    for bench in args.only:
        for variant in args.variants:
            path = args.out / f"{bench}_{variant}.json"
            if path.is_file():
                continue
            t = time.perf_counter()
            res = RUNNERS[bench](VARIANTS[variant], args.quick)
            res = {"variant": variant, "options": {k: v for k, v in VARIANTS[variant].items()}, "quick": args.quick,
                   "threads": torch.get_num_threads(), "seconds": round(time.perf_counter() - t, 1), "result": res}
            write_json_atomic(path, json.loads(json.dumps(res, default=float)))  # numpy scalars as floats
            print(f"{bench} {variant}: {res['seconds']} s -> {path}", flush=True)


if __name__ == "__main__":
    main()

"""Interleaved A/B timing of two checkouts on one machine (before/after a change).

Run: ``.venv/bin/python benchmarks/performance/ab_compare.py --base REV [--sizes 256x256 480x848] [--rounds 4]``

On a shared host the machine's speed drifts by tens of percent within minutes, so two benchmark
runs made at different times cannot show a 5 % change. This script checks ``REV`` out into a
temporary git worktree and alternates fresh subprocesses of the base and the working tree, round
after round, on the same inputs and weights (``bench_inference.recipe_net`` / ``pair_images``).
It prints the min and median seconds per pair of each, their ratio, and the largest flow
difference between the two.
"""
from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]

CHILD = r"""
import json, sys, time, torch
sys.path.insert(0, sys.argv[1])
from bench_inference import pair_images, recipe_net
import doduo
from doduo.model import DoduoModel
h, w, reps, out = int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4]), sys.argv[5]
model = DoduoModel(recipe_net())
src, dst = pair_images(h, w)
times = []
with torch.no_grad():
    flow = model.flow(src, dst)  # warm-up
    for _ in range(reps):
        t = time.perf_counter()
        flow = model.flow(src, dst)
        times.append(time.perf_counter() - t)
torch.save(flow, out)
print(json.dumps({"min_s": min(times), "doduo": doduo.__file__}))
"""


def run_child(tree: Path, h: int, w: int, reps: int, out: Path) -> dict:
    env = {**os.environ, "PYTHONPATH": str(tree / "src")}
    res = subprocess.run([sys.executable, "-c", CHILD, str(HERE), str(h), str(w), str(reps), str(out)],
                         capture_output=True, text=True, env=env, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"{tree}: {(res.stderr.strip().splitlines() or ['?'])[-1]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", required=True, help="git revision to compare the working tree with")
    ap.add_argument("--sizes", nargs="+", default=["256x256", "480x848"])
    ap.add_argument("--rounds", type=int, default=4)
    ap.add_argument("--reps", type=int, default=2, help="timed runs per subprocess (after one warm-up)")
    args = ap.parse_args()
    import torch

    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # a killed run still removes its worktree

    with tempfile.TemporaryDirectory() as tmp:
        base = Path(tmp) / "base"
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(base), args.base],
                       check=True, capture_output=True)
        try:
            trees = {"base": base, "head": ROOT}
            report = {"base": args.base, "rows": []}
            for size in args.sizes:
                h, w = (int(v) for v in size.split("x"))
                times: dict[str, list[float]] = {k: [] for k in trees}
                for _ in range(args.rounds):
                    for name, tree in trees.items():
                        r = run_child(tree, h, w, args.reps, Path(tmp) / f"{name}.pt")
                        if not r["doduo"].startswith(str(tree)):
                            raise RuntimeError(f"{name} imported doduo from {r['doduo']}, not {tree}")
                        times[name].append(r["min_s"])
                a, b = (torch.load(Path(tmp) / f"{k}.pt", weights_only=True) for k in trees)
                row = {"size": size, **{f"{k}_min_s": min(v) for k, v in times.items()},
                       **{f"{k}_median_s": statistics.median(v) for k, v in times.items()},
                       "max_flow_diff_px": float((a - b).abs().max())}
                row["head_over_base_min"] = row["head_min_s"] / row["base_min_s"]
                row["head_over_base_median"] = row["head_median_s"] / row["base_median_s"]
                report["rows"].append(row)
                print(json.dumps(row), flush=True)
        finally:
            subprocess.run(["git", "-C", str(ROOT), "worktree", "remove", "--force", str(base)], check=False)
    print(f"\n| size | base {args.base} s (min / median) | working tree s (min / median) | ratio (min / median) | max flow diff |")
    print("|---|---|---|---|---|")
    for r in report["rows"]:
        print(f"| {r['size']} | {r['base_min_s']:.3f} / {r['base_median_s']:.3f} | {r['head_min_s']:.3f} / "
              f"{r['head_median_s']:.3f} | {r['head_over_base_min']:.3f} / {r['head_over_base_median']:.3f} | "
              f"{r['max_flow_diff_px']:.1e} px |")


if __name__ == "__main__":
    main()

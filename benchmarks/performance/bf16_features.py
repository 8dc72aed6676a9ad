"""The refined default in float32 against its CNN encoder and transformer in bfloat16 (``bf16="features"``, what
``"auto"`` runs where bf16 is native), in one process on the same inputs: the selection set, the small-object set
(held-out photos) and the four ``doduo eval flow`` benchmarks. The rule it was judged by is in
docs/performance.md ("bf16 features"). Usage:

    python benchmarks/performance/bf16_features.py [--json OUT.json] [--threads 2] [--modes off features] [--quick]
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import torch

import doduo
from doduo.eval.benchmarks import BENCHMARKS, FULL, QUICK, evaluate_model, prepare_data
from doduo.precision import native_bf16
from doduo.train.validate import selection_pairs, selection_scores, small_object_pairs, small_object_scores


def headline(r: dict) -> str:
    """One line of the figures the rule reads."""
    c, s = r["castle"], r["stress"]
    return (f"selection {r['selection']['score']:.3f} px, small objects {r['small_objects']['object_epe']:.2f} px, "
            f"Castle delta_avg {100 * c['delta_avg']:.2f} / honest AJ {100 * c['aj_honest']:.2f} / AD {c['ad']:.2f} px, "
            f"Motorcycle EPE {r['motorcycle']['epe']:.3f} px, stress delta_avg {100 * s['homography']['delta_avg']:.2f} / "
            f"{100 * s['nonrigid']['delta_avg']:.2f}, rotation delta_avg {100 * r['rotation']['delta_avg']:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--modes", nargs="+", default=["off", "features"], choices=["off", "features", "prior", "all"])
    ap.add_argument("--quick", action="store_true", help="tiny sets (a smoke run; figures not comparable)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(f"{platform.processor() or platform.machine()}, native bf16: {native_bf16('cpu')}, {args.threads} threads, "
          f"torch {torch.__version__}", flush=True)
    settings = dict(QUICK if args.quick else FULL, quick=args.quick, benchmarks=list(BENCHMARKS))
    data = prepare_data(settings, list(BENCHMARKS))
    sel = selection_pairs(n=2) if args.quick else selection_pairs()
    small = small_object_pairs(n=2) if args.quick else small_object_pairs()
    out = {"native_bf16": native_bf16("cpu"), "threads": args.threads, "quick": args.quick, "modes": {}}
    for mode in args.modes:
        model = doduo.load(bf16=False if mode == "off" else mode)
        start = time.perf_counter()
        r = evaluate_model(model, data, settings)
        r["selection"], r["small_objects"] = selection_scores(model, sel), small_object_scores(model, small)
        r["seconds"] = round(time.perf_counter() - start, 1)
        out["modes"][mode] = r
        print(f"{mode}: {headline(r)} ({r['seconds']:.0f} s)", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

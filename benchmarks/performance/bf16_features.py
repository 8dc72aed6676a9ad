"""The refined default in float32 against its CNN encoder and transformer in bfloat16 (``bf16="features"``, what
``"auto"`` runs where bf16 is native), in one process on the same inputs: the selection set, the small-object set
(held-out photos) and the four ``doduo eval flow`` benchmarks. The rule it was judged by is in
docs/performance.md ("bf16 features"). Usage:

    python benchmarks/performance/bf16_features.py [--json OUT.json] [--threads 2] [--modes off features] [--quick]
    python benchmarks/performance/bf16_features.py --tracks VIDEO [--json OUT.json]   # how far tracks move instead

``--tracks``: the default's tracks of a 10 x 10 grid through 24 frames of VIDEO in each mode, against the first
mode's: the share of points more than 1 px away, the largest distance, the share with the same visibility call.
"""
from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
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


def default_in(mode: str):
    """The refined default with bf16 mode ``mode`` ("off" = float32 throughout, as ``--bf16 off``)."""
    return doduo.load(bf16=False if mode == "off" else mode)


def track_differences(video: str, modes: list[str]) -> dict:
    """Tracks of a 10 x 10 grid through 24 frames of ``video`` in each mode, compared with the first mode's."""
    from doduo.track import grid_points, track_video, video_info

    info = video_info(video)
    points = grid_points(info["height"], info["width"], 10)
    runs = {m: track_video(default_in(m), video, 0, points, max_frames=24, progress=False)
            for m in modes}
    ref = runs[modes[0]]
    out = {}
    for m, r in runs.items():
        d = np.linalg.norm(r.tracks - ref.tracks, axis=-1)  # [N, T] px
        out[m] = {"beyond_1px": float((d > 1).mean()), "max_px": float(d.max()),
                  "same_visibility": float((r.visible == ref.visible).mean()), "points": int(d.size)}
        print(f"{m} against {modes[0]}: {100 * out[m]['beyond_1px']:.1f} % of {d.size} track points > 1 px apart, "
              f"largest {out[m]['max_px']:.1f} px; same visibility call {100 * out[m]['same_visibility']:.1f} %", flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--modes", nargs="+", default=["off", "features"], choices=["off", "features", "prior", "all"])
    ap.add_argument("--quick", action="store_true", help="tiny sets (a smoke run; figures not comparable)")
    ap.add_argument("--tracks", metavar="VIDEO", help="compare tracks through VIDEO instead of the benchmarks")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.tracks:
        out = {"native_bf16": native_bf16("cpu"), "video": args.tracks, "tracks": track_differences(args.tracks, args.modes)}
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=1))
        return
    print(f"{platform.processor() or platform.machine()}, native bf16: {native_bf16('cpu')}, {args.threads} threads, "
          f"torch {torch.__version__}", flush=True)
    settings = dict(QUICK if args.quick else FULL, quick=args.quick, benchmarks=list(BENCHMARKS))
    data = prepare_data(settings, list(BENCHMARKS))
    sel = selection_pairs(n=2) if args.quick else selection_pairs()
    small = small_object_pairs(n=2) if args.quick else small_object_pairs()
    out = {"native_bf16": native_bf16("cpu"), "threads": args.threads, "quick": args.quick, "modes": {}}
    for mode in args.modes:
        model = default_in(mode)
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

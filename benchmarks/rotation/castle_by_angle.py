"""Castle-simu's TAP-Vid benchmark broken down by how far the camera has turned (issue 23, item 5: a sequence
with rotation and exact ground truth).

Castle-simu (ViSP, :mod:`doduo.eval.castle`; rendered, never trained on) is the only sequence on this machine
with exact ground truth whose camera turns far: by frame 40 it has rotated 51 degrees from frame 1 and moved
from 0.60 to 0.40 m of the scene (zoom about x1.5). Every query lies on frame 1, so a frame's gap to the
query frame is its index, and the camera's rotation grows with it. The frames are grouped by that rotation
(:data:`BINS`, degrees) and each group is scored by the project's Castle protocol (``doduo eval flow``:
TAP-Vid "first", 256x256, 256 queries), via its long-range breakdown (``delta_avg_gap{a}-{b}``, the share of
visible points within 1/2/4/8/16 px averaged). Usage:

    python benchmarks/rotation/castle_by_angle.py --json benchmarks/rotation/castle_by_angle.json \\
        [--methods doduo doduo-alone dis farneback]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch

import doduo
from doduo.eval.benchmarks import FULL
from doduo.eval.castle import castle_root, castle_tapvid, read_frame
from doduo.eval.runner import evaluate_tapvid
from doduo.eval.tapvid_protocol import ProtocolConfig

BINS = ((0.0, 12.0), (12.0, 25.0), (25.0, 60.0))  # camera rotation from frame 1 (degrees): the training range, beyond it, the issue's
LOADERS = {  # method -> doduo.load arguments
    "doduo": (("doduo",), {}),
    "doduo-alone": (("doduo",), {"refine": None}),
    "dis": (("dis",), {}),
    "farneback": (("farneback",), {}),
}


def camera_motion(frames: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """Per frame: its camera's rotation from the first frame's (degrees) and the zoom (first frame's median
    scene depth over this frame's)."""
    root = castle_root()
    reads = [read_frame(root, i) for i in frames]
    r0 = reads[0][2][:3, :3]
    angles = np.array([np.degrees(np.arccos(np.clip((np.trace(p[:3, :3] @ r0.T) - 1) / 2, -1.0, 1.0))) for _, _, p in reads])
    depth = np.array([np.median(d[d > 0]) for _, d, _ in reads])
    return angles, depth[0] / depth


def gap_buckets(angles: np.ndarray) -> list[tuple[int, int]]:
    """The frame-gap range of each bin of :data:`BINS` (the rotation grows with the frame, checked)."""
    if np.any(np.diff(angles) < -0.5):
        raise ValueError("the camera's rotation from frame 1 does not grow with the frame; the bins need another grouping")
    out = []
    for lo, hi in BINS:
        idx = np.nonzero((angles > lo) & (angles <= hi))[0] if lo > 0 else np.nonzero((angles <= hi) & (np.arange(len(angles)) > 0))[0]
        if idx.size == 0:
            raise ValueError(f"no frame has a camera rotation of {lo}-{hi} degrees from frame 1; change BINS")
        out.append((int(idx.min()), int(idx.max())))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--methods", nargs="+", default=list(LOADERS), choices=list(LOADERS))
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    frames = FULL["castle_frames"]
    angles, zoom = camera_motion(frames)
    buckets = gap_buckets(angles)
    entry = {"castle-simu": castle_tapvid(num_points=FULL["castle_points"], frames=frames)}
    config = ProtocolConfig(query_mode="first", gap_buckets=buckets)
    bins = [{"degrees": list(b), "frames": [frames[lo], frames[hi]], "rotation": [round(float(angles[lo]), 1), round(float(angles[hi]), 1)],
             "zoom": [round(float(zoom[lo]), 2), round(float(zoom[hi]), 2)]} for b, (lo, hi) in zip(BINS, buckets)]
    for b in bins:
        print(f"bin {b['degrees']} deg: frames {b['frames'][0]}-{b['frames'][1]}, rotation {b['rotation'][0]}-{b['rotation'][1]} deg, "
              f"zoom x{b['zoom'][0]}-{b['zoom'][1]}", flush=True)
    results = {}
    for name in args.methods:
        a, kw = LOADERS[name]
        model = doduo.load(*a, **kw)
        start = time.perf_counter()
        mean = evaluate_tapvid(model, entry, config, (256, 256), progress=False)["mean"]
        results[name] = {"delta_avg": mean["delta_avg"], "ad": mean["ad"],
                         "delta_avg_by_bin": [mean[f"delta_avg_gap{lo}-{hi}"] for lo, hi in buckets],
                         "seconds": round(time.perf_counter() - start, 1)}
        r = results[name]
        print(f"{name}: delta_avg {100 * r['delta_avg']:.1f} %, by rotation bin "
              + " / ".join(f"{100 * v:.1f}" for v in r["delta_avg_by_bin"]) + f" % ({r['seconds']:.0f} s)", flush=True)
    Path(args.json).write_text(json.dumps({"bins": bins, "threads": args.threads, "methods": results}, indent=1))


if __name__ == "__main__":
    main()

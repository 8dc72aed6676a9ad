"""How much of what moves gets a segment / enters the visible region (issue 12, item 3).

Ground truth without labels on opencv-doc's ``vtest.avi`` (static camera, pedestrians): a per-pixel
median background over every 3rd decoded frame (at the training size 240x320), ``|frame - background|``
(max over RGB) > 30 grey levels, opening 3x3 + closing 5x5, components under 20 px dropped.

Pairs exactly as the trainer makes them (:class:`doduo.train.data.PairDataset`, the data settings of
``configs/default.yaml`` on ``vtest.avi`` alone: 240x320 -> one fixed 192x256 crop per frame, every
6th frame, target 1-3 s away at the video's own 10 fps, either direction, seed 12345). The top-k
ranking uses ``corr_max`` of the shipped default model (``doduo.load().net``, bf16 autocast as in
training, fp32 DINOv2 tokens).

For each method, pooled over all pairs:
* ``any``: share of moving source pixels inside any kept segment (or the moving region);
* ``selected``: share inside the selected visible region (union of the top-k [+ moving region]);
* ``selected_in_view``: the same, counting only moving pixels whose frame position lies inside the
  target's crop (the others cannot be visible in the target);
* ``visible_fraction``: mean share of the crop in the visible region;
* ``moving_precision`` (motion methods): share of the moving-region pixels that are moving in the
  ground truth, and ``moving_share`` its mean share of the crop.

A second table runs the motion cue alone on the other default training clips (no ground truth;
moving cameras among them) and reports the share of the crop it flags.

Run (2-core CPU, about 6 minutes for 120 pairs):
    OMP_NUM_THREADS=1 nice -n 19 .venv/bin/python benchmarks/segment_coverage/segment_coverage.py --pairs 120
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml

from doduo.io import normalize
from doduo.train.config import DataConfig
from doduo.train.data import PairDataset, apply_crop, one_hot_segments
from doduo.train.motion import motion_segments, moving_mask
from doduo.train.segment import FeatureSegmenter
from doduo.train.media import discover_clips
from doduo.train.visible import select_segments

VTEST = "/usr/share/doc/opencv-doc/examples/data/vtest.avi"
ROOT = Path(__file__).resolve().parents[2]
SEED = 12345
MAX_SEGMENTS = 32
TOP_K = 2

# name -> (k-means clusters, area cut before top-k, motion cue)
METHODS = {
    "official (k=6, cut 5 %)": dict(clusters=6, cut=0.05, motion=None),
    "no area cut (k=6, cut 0.5 %)": dict(clusters=6, cut=0.0, motion=None),
    "more clusters (k=12, cut 1 %)": dict(clusters=12, cut=0.01, motion=None),
    "official + change mask (no ghost test)": dict(clusters=6, cut=0.05, motion="change"),
    "official + moving region (proposed)": dict(clusters=6, cut=0.05, motion="moving"),
}


class FramesClip:
    """vtest.avi decoded once, sequentially (exact frames), in RGB."""

    def __init__(self, path: str) -> None:
        cap = cv2.VideoCapture(path)
        self.fps = float(cap.get(cv2.CAP_PROP_FPS) or 25.0)
        frames = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            frames.append(cv2.cvtColor(f, cv2.COLOR_BGR2RGB))
        cap.release()
        self.frames = frames
        self.name, self.num_frames = Path(path).stem, len(frames)

    def read(self, index: int) -> np.ndarray:
        return self.frames[index]


def ground_truth(frames_small: np.ndarray, threshold: float = 30.0) -> np.ndarray:
    """Moving masks ``[T, H, W]`` bool from a per-pixel median background."""
    bg = np.median(frames_small[::3], axis=0).astype(np.float32)  # [H, W, 3]
    out = np.zeros(frames_small.shape[:3], bool)
    k_open = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3, 3))
    k_close = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (5, 5))
    for t, f in enumerate(frames_small):
        m = (np.abs(f.astype(np.float32) - bg).max(-1) > threshold).astype(np.uint8)
        m = cv2.morphologyEx(cv2.morphologyEx(m, cv2.MORPH_OPEN, k_open), cv2.MORPH_CLOSE, k_close)
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
        keep = np.zeros(n, bool)
        keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= 20
        out[t] = keep[lab]
    return out


def in_view(crop_src, crop_dst) -> np.ndarray:
    """Source-crop pixels whose frame position lies inside the target crop ``[h, w]`` bool."""
    ys = np.arange(crop_src.h) + crop_src.top
    xs = np.arange(crop_src.w) + crop_src.left
    iy = (ys >= crop_dst.top) & (ys < crop_dst.top + crop_dst.h)
    ix = (xs >= crop_dst.left) & (xs < crop_dst.left + crop_dst.w)
    return iy[:, None] & ix[None, :]


def data_config(videos, frame_dirs) -> DataConfig:
    return DataConfig(videos=list(videos), frame_dirs=list(frame_dirs), interval_seconds=[1.0, 3.0], frame_rate=25.0,
                      frame_stride=6, base_size=[240, 320], crop_size=[192, 256], crops_per_frame=1,
                      segments="kmeans", max_segments=MAX_SEGMENTS)


def change_only(src: np.ndarray, dst: np.ndarray) -> np.ndarray:
    """The ablation: every changed pixel (mover and its ghost), no source/target decision."""
    from doduo.train.motion import align_target, change_mask, global_alignment

    a, _ = global_alignment(src, dst)
    aligned, valid = align_target(dst, a, src.shape[:2])
    return change_mask(src, aligned, valid)


def run_vtest(n_pairs: int, log) -> dict:
    clip = FramesClip(VTEST)
    log(f"vtest.avi: {clip.num_frames} frames decoded, {clip.fps:g} fps")
    cfg = data_config([VTEST], [])
    ds = PairDataset([clip], cfg, SEED)
    small = np.stack([cv2.resize(f, (320, 240), interpolation=cv2.INTER_AREA) for f in clip.frames])
    gt_all = ground_truth(small)
    log(f"ground truth: moving share of a 240x320 frame {gt_all.mean():.4f} (mean over frames)")

    import doduo

    net = doduo.load(refine=None).net.eval()  # the network itself (the default is refined: no .net)
    segmenters = {c: FeatureSegmenter(clusters=c, max_segments=MAX_SEGMENTS, seed=SEED)
                  for c in sorted({m["clusters"] for m in METHODS.values()})}
    acc = {name: {"moving": 0, "moving_in_view": 0, "any": 0, "selected": 0, "selected_in_view": 0,
                  "visible": 0.0, "moving_region": 0, "moving_region_true": 0, "per_pair": []} for name in METHODS}
    pairs, t_motion, t_change = [], 0.0, 0.0
    t0 = time.perf_counter()
    for n in range(n_pairs):
        s = ds.spec(n)
        src = ds.crop_frame(0, s.src, s.crop_src)  # uint8 [H, W, 3]
        dst = ds.crop_frame(0, s.dst, s.crop_dst)
        gt = apply_crop(gt_all[s.src].astype(np.uint8), s.crop_src, cv2.INTER_NEAREST) > 0  # [H, W]
        view = in_view(s.crop_src, s.crop_dst)
        x = torch.from_numpy(np.stack([src, dst])).permute(0, 3, 1, 2).float() / 255.0
        xn = normalize(x)
        with torch.no_grad():
            tok = net.semantic(xn).float()  # [2, h*w, C']
            with torch.autocast("cpu", dtype=torch.bfloat16):
                out = net(xn[:1], xn[1:], sem_src=tok[:1], sem_dst=tok[1:])
        corr_max = out.corr_max.float()  # [1, h, w]
        grid = (src.shape[0] // 8, src.shape[1] // 8)
        ids_by_k = {c: torch.from_numpy(seg(src, tok[0], grid))[None] for c, seg in segmenters.items()}
        tm = time.perf_counter()
        mv = motion_segments(moving_mask(src, dst)) >= 0
        t_motion += time.perf_counter() - tm
        tm = time.perf_counter()
        ch = motion_segments(change_only(src, dst)) >= 0
        t_change += time.perf_counter() - tm
        pairs.append({"n": n, "src": s.src, "dst": s.dst, "moving_share": float(gt.mean())})
        for name, m in METHODS.items():
            segs = one_hot_segments(ids_by_k[m["clusters"]], MAX_SEGMENTS)  # [1, N, H, W]
            if m["cut"] > 0:
                segs = segs * (segs.mean(dim=(-2, -1)) >= m["cut"])[..., None, None]
            moving = None
            if m["motion"] is not None:
                moving = torch.from_numpy(mv if m["motion"] == "moving" else ch)[None].float()
            _, union = select_segments(corr_max, segs, TOP_K, moving=moving)
            anyseg = segs.sum(1) > 0
            if moving is not None:
                anyseg = anyseg | (moving > 0)
            u = union[0].numpy() > 0
            a = acc[name]
            a["moving"] += int(gt.sum())
            a["moving_in_view"] += int((gt & view).sum())
            a["any"] += int((gt & anyseg[0].numpy()).sum())
            a["selected"] += int((gt & u).sum())
            a["selected_in_view"] += int((gt & view & u).sum())
            a["visible"] += float(u.mean())
            if moving is not None:
                mr = moving[0].numpy() > 0
                a["moving_region"] += int(mr.sum())
                a["moving_region_true"] += int((mr & gt).sum())
            if gt.sum() > 0:
                a["per_pair"].append(float((gt & u).sum() / gt.sum()))
        if (n + 1) % 10 == 0:
            log(f"  {n + 1}/{n_pairs} pairs, {time.perf_counter() - t0:.0f} s")
    npx = 192 * 256
    rows = {}
    for name, a in acc.items():
        row = {
            "any": a["any"] / max(1, a["moving"]),
            "selected": a["selected"] / max(1, a["moving"]),
            "selected_in_view": a["selected_in_view"] / max(1, a["moving_in_view"]),
            "selected_per_pair_mean": float(np.mean(a["per_pair"])) if a["per_pair"] else None,
            "visible_fraction": a["visible"] / n_pairs,
        }
        if METHODS[name]["motion"] is not None:
            row["moving_precision"] = a["moving_region_true"] / max(1, a["moving_region"])
            row["moving_share"] = a["moving_region"] / (n_pairs * npx)
        rows[name] = row
    ref = next(iter(acc.values()))
    return {
        "pairs": n_pairs,
        "gt_moving_share": ref["moving"] / (n_pairs * npx),
        "gt_moving_in_view_share_of_moving": ref["moving_in_view"] / max(1, ref["moving"]),
        "seconds_per_pair_motion_cue": t_motion / n_pairs,
        "seconds_per_pair_change_mask": t_change / n_pairs,
        "methods": rows,
        "pair_list": pairs,
    }


def run_other_clips(n_pairs: int, log) -> dict:
    """The motion cue on the other default training clips (no ground truth): flagged share of the crop."""
    d = yaml.safe_load((ROOT / "configs" / "default.yaml").read_text())["data"]
    videos = [v for v in d["videos"] if not v.endswith("vtest.avi")]
    out = {}
    for clip in discover_clips(videos, d["frame_dirs"], d["frame_rate"]):
        cfg = data_config([], [])
        try:
            ds = PairDataset([clip], cfg, SEED)
        except ValueError as exc:
            log(f"  {clip.name}: skipped ({exc})")
            continue
        shares = []
        for n in range(n_pairs):
            s = ds.spec(n)
            src, dst = ds.crop_frame(0, s.src, s.crop_src), ds.crop_frame(0, s.dst, s.crop_dst)
            if src.ndim == 2:
                src, dst = np.repeat(src[..., None], 3, -1), np.repeat(dst[..., None], 3, -1)
            shares.append(float((motion_segments(moving_mask(src, dst)) >= 0).mean()))
        out[clip.name] = {"pairs": n_pairs, "mean_flagged_share": float(np.mean(shares)),
                          "pairs_with_any": int(np.sum(np.array(shares) > 0)),
                          "max_flagged_share": float(np.max(shares))}
        log(f"  {clip.name}: flagged {out[clip.name]['mean_flagged_share']:.4f} of the crop on average")
    return out


def markdown(res: dict, command: str) -> str:
    v = res["vtest"]
    lines = [
        "# Segment coverage of moving pixels (vtest.avi)",
        "",
        f"Command: `{command}`",
        "",
        f"{v['pairs']} training pairs (trainer's PairDataset, default data settings on vtest.avi, seed {SEED}); "
        f"ground-truth moving share of a crop {v['gt_moving_share']:.4f}; "
        f"{v['gt_moving_in_view_share_of_moving']:.3f} of the moving pixels lie inside the target crop. "
        "Top-2 by `corr_max` of the shipped default model.",
        "",
        "| method | any segment | selected (top-2 [+ moving]) | selected, in target view | per-pair mean | visible fraction | moving precision | moving share |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, r in v["methods"].items():
        mp = f"{r['moving_precision']:.3f}" if "moving_precision" in r else "-"
        ms = f"{r['moving_share']:.4f}" if "moving_share" in r else "-"
        lines.append(f"| {name} | {r['any']:.3f} | {r['selected']:.3f} | {r['selected_in_view']:.3f} | "
                     f"{r['selected_per_pair_mean']:.3f} | {r['visible_fraction']:.3f} | {mp} | {ms} |")
    lines += ["", f"Motion cue: {v['seconds_per_pair_motion_cue'] * 1000:.0f} ms per pair on this CPU "
              f"(change mask alone {v['seconds_per_pair_change_mask'] * 1000:.0f} ms).", "",
              "Notes: `selected` counts all moving source pixels, `in target view` only those whose frame position "
              "lies inside the target's crop. vtest.avi reports 10 fps, so the trainer's 1-3 s targets are 12-30 "
              "frames away (stride 6). The motion cue's defaults (threshold 30, no shift tolerance, no superpixel "
              "snapping, homography only with 10 % more inliers than the similarity) were chosen on other pairs "
              "of the same video (sample indices 1000-1079, disjoint from the 0-119 measured here) and the "
              "other clips' pairs 1000-1011; the ground truth's threshold (30 on |frame - median|) is "
              "independent of the cue's (30 on |source - aligned target|) but has the same value.", ""]
    if res.get("other_clips"):
        lines += ["## Motion cue on the other default training clips (no ground truth)", "",
                  "| clip | pairs | mean flagged share | pairs with a moving region | max flagged share |", "|---|---|---|---|---|"]
        for name, r in res["other_clips"].items():
            lines.append(f"| {name} | {r['pairs']} | {r['mean_flagged_share']:.4f} | {r['pairs_with_any']} | {r['max_flagged_share']:.4f} |")
        lines.append("")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--pairs", type=int, default=120)
    p.add_argument("--other-pairs", type=int, default=20, help="pairs per other clip (0 = skip that table)")
    p.add_argument("--out", default=str(Path(__file__).with_name("results")),
                   help="writes OUT.json and OUT.md (default: results beside this script)")
    args = p.parse_args()
    torch.set_num_threads(1)
    command = "OMP_NUM_THREADS=1 nice -n 19 .venv/bin/python benchmarks/segment_coverage/segment_coverage.py " + " ".join(sys.argv[1:])

    def log(msg: str) -> None:
        print(msg, flush=True)

    res = {"command": command, "vtest": run_vtest(args.pairs, log)}
    if args.other_pairs > 0:
        log("other clips:")
        res["other_clips"] = run_other_clips(args.other_pairs, log)
    Path(args.out + ".json").write_text(json.dumps(res, indent=1))
    md = markdown(res, command)
    Path(args.out + ".md").write_text(md)
    print(md)


if __name__ == "__main__":
    main()

"""Does the confidence tell the truth? Ranking and calibration on held-out pairs with exact truth.

Sets (none used by calibrate.py; scikit-image's photos are evaluation data, never trained on):

* ``occluders``: scikit-image photos under the synthetic motion with larger shifts and up to three
  independently moving layers (occluders), 480x640, exact flow and occlusion;
* ``stress``: the relit stress set (:mod:`doduo.eval.stress`, 256x256 warps, a grid of points);
* ``motorcycle``: Middlebury 2014 Motorcycle stereo (real, 500x741), pixels with a known disparity.

Figures per model and set: ``auroc`` ranks the confidence of pixels within 2 px against those over
8 px (visible pixels with truth; chance 0.5); ``auroc_right`` ranks "visible and within
TOLERANCE_PX" against the rest (occluded pixels count as wrong where occlusion is known); of the
pixels with confidence >= 0.9, ``share_09`` is their share and ``right_09`` the fraction right;
``reliability`` lists (mean confidence, fraction right, share) per tenth of confidence. For Doduo
models ``auroc_peak`` is the same ranking by the network's peak probability (what ``confidence``
was before). ``visible_accuracy`` / ``occluded_recall`` judge the visibility call on ``occluders``,
and ``balanced_accuracy_call`` / ``balanced_accuracy_fb_call`` compare it with the paper's
forward-backward rule (round trip > 4 px at a 256-px longer side, or out of view).

    python benchmarks/confidence/evaluate.py            # writes evaluate.json and evaluate.md here
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

import doduo
from doduo.eval.resume import write_json_atomic
from doduo.confidence import TOLERANCE_PX
from doduo.conventions import outside_image
from doduo.track.protocol import FB_THRESHOLD
from doduo.viewer.layers import fb_error_map

HERE = Path(__file__).resolve().parent
MODELS = {"doduo+dis": ("doduo", {}), "doduo": ("doduo", {"refine": None}), "dis": ("dis", {})}
OCCLUDER_PHOTOS = ("astronaut.png", "coffee.png", "rocket.jpg", "ihc.png", "camera.png", "hubble_deep_field.jpg",
                   "brick.png", "coins.png", "moon.png", "page.png", "retina.jpg", "grass.png")


def occluder_pairs(n: int = 16, size: tuple[int, int] = (480, 640)) -> list[dict]:
    """``n`` synthetic pairs from scikit-image photos with large motion and moving layers."""
    import skimage

    from doduo.train.config import SyntheticConfig
    from doduo.train.media import PhotoCollection
    from doduo.train.synthetic_data import SyntheticDataset

    root = Path(skimage.__file__).parent / "data"
    photos = PhotoCollection([str(root / f) for f in OCCLUDER_PHOTOS], min_side=256)
    ds = SyntheticDataset(photos, list(range(len(photos))), [], SyntheticConfig(photo_dirs=[], small_motion=0.0), size, seed=424242)
    ds.ranges = replace(ds.ranges, max_shift=0.3, max_layers=3, layer_shift=0.35)
    out = []
    for i in range(n):
        p = ds.render(i)
        out.append({"src": p.src, "dst": p.dst, "flow": p.flow, "known": np.ones(p.valid.shape, bool), "visible": p.valid})
    return out


def stress_pairs() -> list[dict]:
    """The relit stress set as pairs with truth at its grid points (all visible, in view)."""
    from doduo.eval.stress import make_stress_set

    out = []
    for sp in make_stress_set():
        out.append({"src": sp.source, "dst": sp.target, "points": sp.points, "truth": sp.truth})
    return out


def motorcycle_pairs() -> list[dict]:
    """Motorcycle at full size: truth where the disparity is known and its match lies in the right image."""
    from doduo.eval.stereo import load_motorcycle

    left, right, disp = load_motorcycle()
    h, w = disp.shape
    known = np.isfinite(disp)
    xs = np.arange(w)[None, :] - np.where(known, disp, 0)
    known &= xs >= -0.5
    flow = np.stack([np.where(known, -disp, 0), np.zeros_like(disp)], -1).astype(np.float32)
    return [{"src": left, "dst": right, "flow": flow, "known": known, "visible": known}]


@torch.no_grad()
def judge_pair(model, pair: dict) -> dict[str, np.ndarray]:
    """Per scored pixel/point: error (px, NaN where unknown), visible, confidence, visible call, peak probability."""
    res, back = model.predict_bidirectional(pair["src"], pair["dst"])
    flow = res.flow[0].permute(1, 2, 0).cpu().numpy()  # [H, W, 2]
    conf, vis_call = res.confidence[0].cpu().numpy(), res.visible[0].cpu().numpy()
    h, w = flow.shape[:2]  # the paper's forward-backward call: round trip <= 4 px at a 256-px longer side, in view
    trip = fb_error_map(res.flow[0].cpu().numpy(), back.flow[0].cpu().numpy())  # [H, W]
    target = np.stack(np.meshgrid(np.arange(w), np.arange(h)), -1) + flow  # [H, W, 2] (x, y)
    fb_call = (trip <= FB_THRESHOLD * max(h, w) / 256) & ~outside_image(target, (h, w))
    peak = None
    if res.peak_probability is not None:  # the network's peak probability, nearest cell per pixel
        from doduo.conventions import full_to_low_coords

        h, w = flow.shape[:2]
        gy = np.clip(np.round(full_to_low_coords(np.arange(h), res.stride[1])).astype(int), 0, res.peak_probability.shape[1] - 1)
        gx = np.clip(np.round(full_to_low_coords(np.arange(w), res.stride[0])).astype(int), 0, res.peak_probability.shape[2] - 1)
        peak = res.peak_probability[0].cpu().numpy()[gy[:, None], gx[None, :]]
    if "points" in pair:  # sparse truth at integer grid points
        x, y = pair["points"][:, 0].round().astype(int), pair["points"][:, 1].round().astype(int)
        err = np.linalg.norm(pair["points"] + flow[y, x] - pair["truth"], axis=-1)
        return {"err": err, "visible": np.ones(len(err), bool), "conf": conf[y, x], "call": vis_call[y, x],
                "fb_call": fb_call[y, x], "peak": None if peak is None else peak[y, x]}
    err = np.where(pair["known"], np.linalg.norm(flow - pair["flow"], axis=-1), np.nan)
    keep = pair["known"].reshape(-1)
    return {"err": err.reshape(-1)[keep], "visible": pair["visible"].reshape(-1)[keep], "conf": conf.reshape(-1)[keep],
            "call": vis_call.reshape(-1)[keep], "fb_call": fb_call.reshape(-1)[keep],
            "peak": None if peak is None else peak.reshape(-1)[keep]}


def scores(j: dict[str, np.ndarray]) -> dict:
    """The figures of one model on one set (see the module docstring)."""
    from sklearn.metrics import roc_auc_score

    vis, err, conf = j["visible"], j["err"], j["conf"]
    right = vis & (err <= TOLERANCE_PX)
    near, far = vis & (err <= 2), vis & (err > 8)
    sel = near | far
    out = {"points": int(len(err)), "right": float(right.mean()), "occluded": float(1 - vis.mean())}
    out["auroc"] = float(roc_auc_score(near[sel], conf[sel])) if near[sel].any() and far[sel].any() else None
    out["auroc_right"] = float(roc_auc_score(right, conf)) if 0 < right.mean() < 1 else None
    if j["peak"] is not None and out["auroc"] is not None:
        out["auroc_peak"] = float(roc_auc_score(near[sel], j["peak"][sel]))
    hi = conf >= 0.9
    out["share_09"] = float(hi.mean())
    out["right_09"] = float(right[hi].mean()) if hi.any() else None
    bins = np.minimum((conf * 10).astype(int), 9)
    out["reliability"] = [[round(float(conf[bins == k].mean()), 3), round(float(right[bins == k].mean()), 3),
                           round(float((bins == k).mean()), 4)] for k in range(10) if (bins == k).any()]
    out["brier"] = float(np.mean((conf - right) ** 2))
    if (~vis).any():
        out["visible_accuracy"] = float((j["call"] == vis).mean())
        out["occluded_recall"] = float((~j["call"][~vis]).mean())
        for rule in ("call", "fb_call"):  # the model's visibility call, the paper's forward-backward rule
            out[f"balanced_accuracy_{rule}"] = float(0.5 * (j[rule][vis].mean() + (~j[rule][~vis]).mean()))
    return out


def table(report: dict) -> str:
    """The report as a Markdown table."""
    rows = ["| set | model | AUROC (≤2 vs >8 px) | AUROC peak prob. | AUROC right | share conf ≥ 0.9 | right of conf ≥ 0.9 | Brier | "
            "visible acc. | occluded recall | bal. acc. call / fb rule |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]

    def f(v, pct=False):
        return "–" if v is None else (f"{100 * v:.1f} %" if pct else f"{v:.3f}")

    for s, models in report["sets"].items():
        for m, r in models.items():
            rows.append(f"| {s} | {m} | {f(r['auroc'])} | {f(r.get('auroc_peak'))} | {f(r['auroc_right'])} | "
                        f"{f(r['share_09'], True)} | {f(r['right_09'], True)} | {f(r['brier'])} | "
                        f"{f(r.get('visible_accuracy'), True)} | {f(r.get('occluded_recall'), True)} | "
                        f"{f(r.get('balanced_accuracy_call'))} / {f(r.get('balanced_accuracy_fb_call'))} |")
    return "\n".join(rows) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    ap.add_argument("--sets", nargs="+", default=["occluders", "stress", "motorcycle"])
    ap.add_argument("--pairs", type=int, default=16, help="pairs of the occluders set")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", type=Path, default=HERE / "evaluate")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    makers = {"occluders": lambda: occluder_pairs(args.pairs), "stress": stress_pairs, "motorcycle": motorcycle_pairs}
    out_json = args.out.with_suffix(".json")  # runs of some models or sets add to (replace in) the report
    report = json.loads(out_json.read_text()) if out_json.exists() else {"tolerance_px": TOLERANCE_PX, "sets": {}}
    for s in args.sets:
        pairs = makers[s]()
        report["sets"].setdefault(s, {})
        for name in args.models:
            load_name, kw = MODELS[name]
            model = doduo.load(load_name, **kw)
            t0 = time.perf_counter()
            js = [judge_pair(model, p) for p in pairs]
            j = {k: (None if js[0][k] is None else np.concatenate([x[k] for x in js])) for k in js[0]}
            report["sets"][s][name] = scores(j)
            report["sets"][s][name]["seconds"] = round(time.perf_counter() - t0, 1)
            print(s, name, json.dumps({k: v for k, v in report["sets"][s][name].items() if k != "reliability"}), flush=True)
            write_json_atomic(out_json, report)  # after every model: a killed run keeps what it measured
            args.out.with_suffix(".md").write_text(table(report))
    print(table(report))
    return 0


if __name__ == "__main__":
    sys.exit(main())

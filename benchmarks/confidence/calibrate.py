"""Fit the confidence's calibration of a model on the selection set and write it where doduo ships it.

The selection set (held-out photos under synthetic motion with moving layers, exact flow and
occlusion; :mod:`doduo.train.validate`) at 192x256 and at the user sizes 480x640 and 720x1280.
Per pixel, the label of ``confidence`` is "visible in the target and within TOLERANCE_PX of the
truth", that of ``visible`` is "visible in the target"; both are logistic regressions
(scikit-learn) of the model's cues (:mod:`doduo.confidence`). The visibility call's threshold on
P(visible) is the one with the best balanced accuracy (the mean of the visible and the occluded
recall) on the same pixels; the report (``calibrate.json``) compares the call with the paper's
forward-backward rule (round trip > 4 px at a 256-px longer side, or out of view) by that measure,
the rule ``doduo track`` chooses by. No benchmark data is read.

    python benchmarks/confidence/calibrate.py                       # doduo+dis, doduo, generic (DIS)
    python benchmarks/confidence/calibrate.py --models doduo+dis --out /tmp/cal --cache /tmp/cues
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

import doduo
from doduo.confidence import CUES, GENERIC_CUES, TOLERANCE_PX, Calibration
from doduo.track.protocol import FB_THRESHOLD
from doduo.train.validate import selection_pairs, user_size_pairs

HERE = Path(__file__).resolve().parent
SHIPPED = HERE.parents[1] / "src" / "doduo" / "weights" / "calibration"
# calibration name -> (doduo.load arguments, cues used)
MODELS = {
    "doduo+dis": (("doduo",), {}, CUES),
    "doduo": (("doduo",), {"refine": None}, tuple(c for c in CUES if c != "step")),
    "generic": (("dis",), {}, GENERIC_CUES),
}
PIXELS_PER_PAIR = 20000


def all_pairs(sizes: list[tuple[int, int]]) -> list:
    """The selection set's pairs (synthetic and shifts) at 192x256 and at ``sizes``."""
    sets = [selection_pairs()] + list(user_size_pairs({s: 8 for s in sizes}).values())
    return [p for s in sets for kind in ("synthetic", "shift") for p in s[kind]]


@torch.no_grad()
def pair_samples(model, pair, rng: np.random.Generator, cues: tuple[str, ...]) -> tuple[np.ndarray, ...]:
    """Cues ``[n, len(cues)]``, right ``[n]`` and visible ``[n]`` labels of random pixels of one pair, and
    the paper's forward-backward call ``[n]`` there (visible: round trip <= 4 px at a 256-px longer side)."""
    a, b = doduo.io.to_pair(pair.src, pair.dst)
    fwd, bwd = model._predict_bidirectional(a, b)
    c = model.confidence_cues(fwd, bwd, a, b)
    x = torch.stack([c[k][0] for k in cues], -1).reshape(-1, len(cues)).cpu().numpy()  # [HW, K]
    err = np.linalg.norm(fwd.flow[0].permute(1, 2, 0).cpu().numpy() - pair.flow, axis=-1).reshape(-1)
    visible = pair.valid.reshape(-1)
    right = visible & (err <= TOLERANCE_PX)
    h, w = pair.flow.shape[:2]
    fb_call = ((c["fb"][0].expm1() <= FB_THRESHOLD * max(h, w) / 256) & (c["outside"][0] == 0)).reshape(-1).cpu().numpy()
    idx = rng.choice(len(err), size=min(PIXELS_PER_PAIR, len(err)), replace=False)
    return x[idx], right[idx], visible[idx], fb_call[idx]


def balanced_accuracy(call: np.ndarray, visible: np.ndarray) -> float:
    """Mean of the visible recall and the occluded recall of a visibility call."""
    return float(0.5 * (call[visible].mean() + (~call[~visible]).mean()))


def best_threshold(p_visible: np.ndarray, visible: np.ndarray) -> float:
    """The threshold on P(visible) in 0.05 ... 0.95 with the best balanced accuracy."""
    grid = np.round(np.arange(0.05, 0.951, 0.01), 2)
    return float(grid[int(np.argmax([balanced_accuracy(p_visible > t, visible) for t in grid]))])


def samples(name: str, pairs: list, cache: "Path | None") -> tuple[np.ndarray, ...]:
    """:func:`pair_samples` of every pair, concatenated (read from / written to ``cache`` when given)."""
    f = None if cache is None else cache / f"{name}.npz"
    if f is not None and f.exists():
        d = np.load(f)
        return d["x"], d["right"], d["visible"], d["fb_call"]
    load_args, load_kwargs, cues = MODELS[name]
    model = doduo.load(*load_args, **load_kwargs)
    rng = np.random.default_rng(0)
    x, right, visible, fb_call = (np.concatenate(a) for a in zip(*(pair_samples(model, p, rng, cues) for p in pairs)))
    if f is not None:
        cache.mkdir(parents=True, exist_ok=True)
        np.savez(f, x=x, right=right, visible=visible, fb_call=fb_call)
    return x, right, visible, fb_call


def fit(x: np.ndarray, y: np.ndarray) -> tuple[tuple[float, ...], float]:
    """Logistic regression weights and bias of labels ``y`` on cues ``x``."""
    from sklearn.linear_model import LogisticRegression

    m = LogisticRegression(C=1.0, max_iter=2000).fit(x, y)
    return tuple(float(v) for v in m.coef_[0]), float(m.intercept_[0])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    ap.add_argument("--out", type=Path, default=SHIPPED, help="folder of the calibration files")
    ap.add_argument("--sizes", nargs="*", default=["480x640", "720x1280"], help="user sizes HxW besides 192x256")
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--cache", type=Path, default=None, help="keep each model's sampled cues here (refits skip the model runs)")
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    from sklearn.metrics import roc_auc_score

    sizes = [tuple(int(v) for v in s.split("x")) for s in args.sizes]
    pairs = all_pairs(sizes)
    print(f"{len(pairs)} selection pairs at 192x256 and {args.sizes}", flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    log = HERE / "calibrate.json"  # one entry per calibration, kept across runs of some of them
    report = json.loads(log.read_text()) if log.exists() and args.out == SHIPPED else {}
    for name in args.models:
        cues = MODELS[name][2]
        t0 = time.perf_counter()
        x, right, visible, fb_call = samples(name, pairs, args.cache)
        w, bias = fit(x, right)
        vw, vbias = fit(x, visible)
        c = {k: torch.from_numpy(x[:, i]) for i, k in enumerate(cues)}
        p_visible = Calibration(cues=cues, weights=w, bias=bias, visible_weights=vw, visible_bias=vbias).visible_probability(c).numpy()
        threshold = best_threshold(p_visible, visible)
        cal = Calibration(cues=cues, weights=w, bias=bias, visible_weights=vw, visible_bias=vbias, visible_threshold=threshold,
                          fitted_on=f"{name}, {len(pairs)} selection pairs ({', '.join(['192x256'] + args.sizes)}), "
                                    f"{len(right)} pixels, benchmarks/confidence/calibrate.py")
        cal.save(args.out / f"{name}.json")
        conf = cal.confidence(c).numpy()
        report[name] = {"pixels": int(len(right)), "right": float(right.mean()), "visible": float(visible.mean()),
                        "fit_auroc": float(roc_auc_score(right, conf)), "visible_auroc": float(roc_auc_score(visible, p_visible)),
                        "visible_threshold": threshold,
                        "balanced_accuracy": {"model": balanced_accuracy(p_visible > threshold, visible),
                                              "model_at_0.5": balanced_accuracy(p_visible > 0.5, visible),
                                              "fb": balanced_accuracy(fb_call, visible)},
                        "seconds": round(time.perf_counter() - t0, 1)}
        print(name, json.dumps(report[name]), flush=True)
    if args.out == SHIPPED:
        log.write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Fit the confidence's calibration of a model on the selection set and write it where doduo ships it.

The selection set (held-out photos under synthetic motion with moving layers, exact flow and
occlusion; :mod:`doduo.train.validate`) at 192x256 and at the user sizes 480x640 and 720x1280.
Per pixel, the label of ``confidence`` is "visible in the target and within TOLERANCE_PX of the
truth", that of ``visible`` is "visible in the target"; both are logistic regressions
(scikit-learn) of the model's cues (:mod:`doduo.confidence`). No benchmark data is read.

    python benchmarks/confidence/calibrate.py                       # doduo+dis, doduo, generic (DIS)
    python benchmarks/confidence/calibrate.py --models doduo+dis --out /tmp/cal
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
def pair_samples(model, pair, rng: np.random.Generator, cues: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cues ``[n, len(cues)]``, right ``[n]`` and visible ``[n]`` labels of random pixels of one pair."""
    a, b = doduo.io.to_pair(pair.src, pair.dst)
    fwd, bwd = model._predict_bidirectional(a, b)
    c = model.confidence_cues(fwd, bwd, a, b)[0]
    x = torch.stack([c[k][0] for k in cues], -1).reshape(-1, len(cues)).cpu().numpy()  # [HW, K]
    err = np.linalg.norm(fwd.flow[0].permute(1, 2, 0).cpu().numpy() - pair.flow, axis=-1).reshape(-1)
    visible = pair.valid.reshape(-1)
    right = visible & (err <= TOLERANCE_PX)
    idx = rng.choice(len(err), size=min(PIXELS_PER_PAIR, len(err)), replace=False)
    return x[idx], right[idx], visible[idx]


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
        load_args, load_kwargs, cues = MODELS[name]
        model = doduo.load(*load_args, **load_kwargs)
        rng = np.random.default_rng(0)
        t0 = time.perf_counter()
        xs, rs, vs = zip(*(pair_samples(model, p, rng, cues) for p in pairs))
        x, right, visible = np.concatenate(xs), np.concatenate(rs), np.concatenate(vs)
        w, bias = fit(x, right)
        vw, vbias = fit(x, visible)
        cal = Calibration(cues=cues, weights=w, bias=bias, visible_weights=vw, visible_bias=vbias,
                          fitted_on=f"{model.name}, {len(pairs)} selection pairs (192x256, {', '.join(args.sizes)}), "
                                    f"{len(right)} pixels, benchmarks/confidence/calibrate.py")
        cal.save(args.out / f"{name}.json")
        conf = cal.confidence({k: torch.from_numpy(x[:, i]) for i, k in enumerate(cues)}).numpy()
        report[name] = {"pixels": int(len(right)), "right": float(right.mean()), "visible": float(visible.mean()),
                        "fit_auroc": float(roc_auc_score(right, conf)), "seconds": round(time.perf_counter() - t0, 1)}
        print(name, json.dumps(report[name]), flush=True)
    if args.out == SHIPPED:
        log.write_text(json.dumps(report, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Gated test-time rotations chosen by the fixed selection rule (issue 23; rule in docs/training.md,
"Gated test-time rotations", written before this script was first run).

Every hypothesis of the default model with ``test_rotations=8`` is computed once per pair
(:meth:`doduo.interface.CorrespondenceModel.rotation_hypotheses`: the plain prediction, then the target
turned by 45°, 90°, ...); each candidate (N, gate τ, margin m) is the library's own choice among them
(:func:`doduo.rotations.most_confident`, whole image; N = 4 uses the turns by 0/90/180/270°). The two sets
are those of ``select_test_rotations.py``, rendered from the *held-out* selection photos only:

* the selection set: its ``score`` (mean of the synthetic and the shift pooled EPE) may grow by at most 1 %
  over the plain model's;
* the rotated selection set: pooled mean end-point error, lower is better.

The rule picks the lowest rotated-set error among the passing candidates if it is more than 5 % below the
plain model's (ties: smaller N, lower τ, larger m), else none. Usage (about 15 min on 2 cores):

    python benchmarks/rotation/select_rotation_gate.py --json benchmarks/rotation/selection_gate.json
    python benchmarks/rotation/select_rotation_gate.py --margins 0 0.025 0.05 0.075 0.1 \
        --json benchmarks/rotation/selection_gate_margins.json          # the finer margins' rule
    python benchmarks/rotation/select_rotation_gate.py --margins 0 0.025 0.05 0.075 0.1 --moderate 24 \
        --incumbent "N=8 gate=0.1 margin=0.1" --json benchmarks/rotation/selection_gate_moderate.json  # with moderate rolls
"""
from __future__ import annotations

import itertools
import json
import time
from typing import Optional

import numpy as np
import torch

import doduo
from doduo.rotations import most_confident
from doduo.train.validate import selection_pairs
from select_test_rotations import MIN_GAIN, MODERATE, ROTATED, SCORE_SLACK, rotated_pairs, set_options

ANGLES = 8  # hypotheses computed once; N = 4 takes every other one
NS = (4, 8)
GATES = (0.1, 0.2, 0.3, 0.4, 0.5)
MARGINS = (0.0, 0.1)


def candidates(margins: tuple[float, ...] = MARGINS) -> list[tuple[int, Optional[float], float]]:
    """The plain model (1, None, 0) then every (N, τ, m) of the rule, in its tie-breaking order."""
    return [(1, None, 0.0)] + [(n, g, m) for n, g, m in itertools.product(NS, GATES, sorted(margins, reverse=True))]


def key(c: tuple) -> str:
    n, g, m = c
    return "plain" if n == 1 else f"N={n} gate={g} margin={m}"


class Pooled:
    """Pooled end-point error statistics of one candidate on one set."""

    def __init__(self):
        self.sum = self.n = self.within_8 = self.within_1 = 0.0
        self.turned = self.pairs = 0

    def add(self, err: np.ndarray, turned: bool) -> None:
        self.sum += float(err.sum())
        self.n += err.size
        self.within_8 += float((err < 8).sum())
        self.within_1 += float((err < 1).sum())
        self.pairs += 1
        self.turned += int(turned)

    def summary(self) -> dict:
        return {"epe": self.sum / max(self.n, 1), "within_8": self.within_8 / max(self.n, 1),
                "within_1": self.within_1 / max(self.n, 1), "pairs_turned": self.turned, "pairs": self.pairs}


def score_set(model, pairs: list, stats: dict, log: list, name: str, margins: tuple[float, ...] = MARGINS) -> None:
    """Add every candidate's errors on ``pairs`` to ``stats[candidate key][name]``; per-pair confidences to ``log``."""
    for i, p in enumerate(pairs):
        hyps = model.rotation_hypotheses(p.src, p.dst)  # [plain, 45°, 90°, ...], judged
        means = [float(h.confidence.mean()) for h in hyps]
        log.append({"set": name, "pair": i, "mean_confidence": [round(c, 4) for c in means]})
        for c in candidates(margins):
            n, gate, margin = c
            chosen_from = hyps[:: ANGLES // n]  # N = 8: all; 4: 0/90/180/270°; 1: the plain one
            res = most_confident(chosen_from, "image", gate, margin)
            err = np.linalg.norm(res.flow[0].permute(1, 2, 0).cpu().numpy() - p.flow, axis=-1)[p.valid]
            turned = not torch.equal(res.flow, hyps[0].flow)
            stats[key(c)].setdefault(name, Pooled()).add(err, turned)


def choose(results: dict, margins: tuple[float, ...] = MARGINS, incumbent: Optional[str] = None) -> Optional[str]:
    """The rule (module docstring) on ``{key: {"score", "rotated_epe"}}``: the chosen key, or None.

    With a moderate-roll set (``"moderate_epe"`` in the results; docs/training.md, "A moderate-roll selection
    set"), the error ranked is the mean of the two rotated sets'. The winner must beat ``incumbent``'s error
    (the current default; without one, the plain model's) by more than 5 %, else the incumbent stays (None:
    no gate)."""
    plain = results["plain"]
    passing = [key(c) for c in candidates(margins)[1:] if results[key(c)]["score"] <= plain["score"] * (1 + SCORE_SLACK)]
    if not passing:
        return incumbent

    def err(k: str) -> float:
        r = results[k]
        return 0.5 * (r["rotated_epe"] + r["moderate_epe"]) if "moderate_epe" in r else r["rotated_epe"]

    best = min(passing, key=err)  # min keeps the first of ties: the rule's order
    return best if err(best) < err(incumbent or "plain") * (1 - MIN_GAIN) else incumbent


def main() -> None:
    ap = set_options(__doc__)
    ap.add_argument("--margins", type=float, nargs="+", default=list(MARGINS),
                    help="margins m of the candidates (default: the first rule's 0 and 0.1)")
    ap.add_argument("--moderate", type=int, default=0,
                    help="pairs of the moderate-roll selection set (rolls up to 60°, zoom x0.7-1.4); 0 = none")
    ap.add_argument("--incumbent", default=None, help="the current default's candidate key, e.g. 'N=8 gate=0.1 margin=0.1'")
    args = ap.parse_args()
    margins = tuple(args.margins)
    size = tuple(args.size)
    start = time.perf_counter()
    sel = selection_pairs(**({"n": args.selection_pairs} if args.selection_pairs else {}), size=size)
    sets = {"synthetic": sel["synthetic"], "shift": sel["shift"], "rotated": rotated_pairs(args.pairs, size)}
    if args.moderate:
        sets["moderate"] = rotated_pairs(args.moderate, size, seed=23, ranges=MODERATE)
    model = doduo.load(test_rotations=ANGLES)
    stats: dict = {key(c): {} for c in candidates(margins)}
    log: list = []
    for name, pairs in sets.items():
        score_set(model, pairs, stats, log, name, margins)
        print(f"{name}: {len(pairs)} pairs scored ({time.perf_counter() - start:.0f} s)", flush=True)
    results = {}
    for k, per_set in stats.items():
        s = {name: pooled.summary() for name, pooled in per_set.items()}
        results[k] = {"score": 0.5 * (s["synthetic"]["epe"] + s["shift"]["epe"]), "rotated_epe": s["rotated"]["epe"],
                      "rotated_within_8": s["rotated"]["within_8"], "sets": s}
        if "moderate" in s:
            results[k] |= {"moderate_epe": s["moderate"]["epe"], "moderate_within_8": s["moderate"]["within_8"]}
        moderate = f", moderate set EPE {results[k]['moderate_epe']:.2f} px" if "moderate_epe" in results[k] else ""
        print(f"{k}: selection score {results[k]['score']:.3f} px, rotated set EPE {results[k]['rotated_epe']:.2f} px{moderate} "
              f"(within 8 px {100 * results[k]['rotated_within_8']:.1f} %); turned pairs: "
              + ", ".join(f"{name} {v['pairs_turned']}/{v['pairs']}" for name, v in s.items()), flush=True)
    picked = choose(results, margins, args.incumbent)
    print(f"selected: {picked or 'no gate (the plain model stays)'}")
    with open(args.json, "w") as f:
        json.dump({"size": list(size), "rotated_pairs": args.pairs, "ranges": vars(ROTATED) | {"scale": list(ROTATED.scale)}, "margins": list(margins),
                   "candidates": results, "selected": picked, "per_pair": log,
                   "seconds": round(time.perf_counter() - start, 1)}, f, indent=1)


if __name__ == "__main__":
    main()

"""Test-time rotations chosen by the fixed selection rule (issue 23; rule in docs/training.md, "Test-time rotations").

Candidates: ``test_rotations`` = 1 (none), 4 (every 90°), 8 (every 45°) on the default model. Two sets,
both rendered from the *held-out* selection photos only (never a benchmark image):

* the selection set (:func:`doduo.train.validate.selection_scores`): its ``score`` must stay within 1 %
  of the plain model's (turned hypotheses must not hurt ordinary motion);
* the rotated selection set: ``--pairs`` pairs at the selection size whose whole frame turns by up to
  ±180° and zooms by ×0.5–2, with lighting changes (no moving layers): mean end-point error over valid
  pixels, lower is better.

The rule picks the candidate with the lowest rotated-set error among those passing the first check, and
keeps 1 unless that lowers the rotated-set error by more than 5 %. Usage (about 20 min on 2 cores):

    python benchmarks/rotation/select_test_rotations.py --json benchmarks/rotation/selection.json
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

import doduo
from doduo.train.config import SyntheticConfig
from doduo.train.media import PhotoCollection
from doduo.train.synthetic import MotionRanges
from doduo.train.synthetic_data import validation_pairs
from doduo.train.validate import SELECTION_HOLDOUT_EVERY, SELECTION_PHOTO_DIRS, SELECTION_SIZE, pair_epe, selection_pairs, selection_scores

CANDIDATES = (1, 4, 8)
ROTATED = MotionRanges(max_rotation=180.0, scale=(0.5, 2.0), max_layers=0, nonrigid=0.0)  # whole frame, lighting on
MODERATE = MotionRanges(max_rotation=60.0, scale=(0.7, 1.4), max_layers=0, nonrigid=0.0)  # rolls up to 60°, zoom x0.7-1.4
SCORE_SLACK = 0.01  # the selection score may grow by at most 1 %
MIN_GAIN = 0.05  # a rotated-set error at least 5 % lower than the plain model's


def rotated_pairs(n: int, size: tuple[int, int], seed: int = 11, ranges: MotionRanges = ROTATED) -> list:
    """``n`` rotated-and-zoomed pairs of the held-out selection photos (exact flow, validity); ``ranges``: the
    rotated selection set's (default) or :data:`MODERATE`, the moderate-roll set's (seed 23)."""
    photos = PhotoCollection(list(SELECTION_PHOTO_DIRS))
    syn = SyntheticConfig(photo_dirs=list(SELECTION_PHOTO_DIRS), holdout_every=SELECTION_HOLDOUT_EVERY)
    return validation_pairs(photos, syn, size, n=n, seed=seed, ranges=ranges)


def choose(results: dict) -> int:
    """The rule (module docstring) on ``{n: {"score", "rotated_epe"}}``."""
    plain = results[1]
    allowed = [n for n in results if results[n]["score"] <= plain["score"] * (1 + SCORE_SLACK)]
    best = min(allowed, key=lambda n: results[n]["rotated_epe"])
    return best if results[best]["rotated_epe"] < plain["rotated_epe"] * (1 - MIN_GAIN) else 1


def set_options(doc: str) -> argparse.ArgumentParser:
    """A parser with the options of the two sets (--pairs, --selection-pairs, --size) and --json."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--json", required=True)
    ap.add_argument("--pairs", type=int, default=24, help="rotated selection pairs (default 24)")
    ap.add_argument("--selection-pairs", type=int, default=None, help="pairs of the selection set (default: the rule's)")
    ap.add_argument("--size", type=int, nargs=2, default=SELECTION_SIZE, metavar=("H", "W"),
                    help="size of both sets (default: the rule's); other values only for smoke checks")
    return ap


def main() -> None:
    ap = set_options(__doc__)
    ap.add_argument("--candidates", type=int, nargs="+", default=list(CANDIDATES))
    ap.add_argument("--choice", choices=("image", "pixel"), default="image",
                    help="how the hypotheses are chosen among (doduo.rotations; default image)")
    args = ap.parse_args()
    size = tuple(args.size)
    sel = selection_pairs(**({"n": args.selection_pairs} if args.selection_pairs else {}), size=size)
    rot = rotated_pairs(args.pairs, size)
    results = {}
    for n in args.candidates:
        model = doduo.load(test_rotations=n, rotation_gate=None, rotation_margin=0.0)  # ungated, as when it was run
        model.rotation_choice = args.choice
        start = time.perf_counter()
        scores = selection_scores(model, sel)
        errs = np.concatenate([pair_epe(model, p.src, p.dst, p.flow, p.valid) for p in rot])
        results[n] = {**scores, "rotated_epe": float(errs.mean()), "rotated_within_8": float((errs < 8).mean()),
                      "seconds": round(time.perf_counter() - start, 1)}
        print(f"test_rotations {n}: selection score {scores['score']:.2f} px, rotated set EPE {results[n]['rotated_epe']:.2f} px "
              f"(within 8 px {100 * results[n]['rotated_within_8']:.1f} %), {results[n]['seconds']} s", flush=True)
    picked = choose(results) if 1 in results else None
    print(f"selected: test_rotations {picked}")
    with open(args.json, "w") as f:
        json.dump({"size": list(size), "rotated_pairs": args.pairs, "choice": args.choice, "ranges": vars(ROTATED) | {"scale": list(ROTATED.scale)},
                   "candidates": {str(n): r for n, r in results.items()}, "selected": picked}, f, indent=1)


if __name__ == "__main__":
    main()

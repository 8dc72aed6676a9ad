"""What the distillation teacher labels on small objects moving far: on the small-object set (held-out photos,
``doduo.train.validate.small_object_pairs``), the share of the object's and of the background's pixels that
``doduo.train.distill.Teacher`` labels (forward-backward consistent within ``--round-trip`` px, in view), and how many of the
object's labels lie within 2 px of the exact flow. Usage:

    python benchmarks/training/default_distill_long/teacher_labels.py [--weights W] [--pairs 24] [--json OUT.json]
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from doduo.loading import load_as_default
from doduo.pretrained import bundled_weights
from doduo.train.distill import Teacher
from doduo.train.validate import small_object_pairs


def _image(a: np.ndarray) -> torch.Tensor:
    return torch.from_numpy(a).permute(2, 0, 1)[None].float() / 255.0  # [1, 3, H, W] in [0, 1]


def shares(pairs: list, labels: list) -> dict:
    """Labelled shares of the object's and the background's valid pixels, and the object labels' accuracy.

    ``labels``: per pair, the labelled pixels [H, W] (bool) and the labels' flow [H, W, 2] (x, y)."""
    n = {"object": 0, "background": 0, "object_labelled": 0, "background_labelled": 0, "object_right": 0, "object_as_background": 0}
    for p, (labelled, flow) in zip(pairs, labels):
        err = np.linalg.norm(flow - p.flow, axis=-1)  # [H, W]
        obj, bg = (p.surface > 0) & p.valid, (p.surface == 0) & p.valid
        n["object"] += int(obj.sum())
        n["background"] += int(bg.sum())
        n["object_labelled"] += int((labelled & obj).sum())
        n["background_labelled"] += int((labelled & bg).sum())
        n["object_right"] += int((labelled & obj & (err < 2.0)).sum())
        background = np.median(p.flow[bg], axis=0)  # [2]: the background's motion
        follows = np.linalg.norm(flow - background, axis=-1) < 4.0  # [H, W]
        n["object_as_background"] += int((labelled & obj & (err >= 2.0) & follows).sum())
    return {"object_labelled": n["object_labelled"] / n["object"], "background_labelled": n["background_labelled"] / n["background"],
            "object_labels_within_2px": n["object_right"] / max(1, n["object_labelled"]),
            "wrong_object_labels_following_the_background": n["object_as_background"]
            / max(1, n["object_labelled"] - n["object_right"]),
            "pixels": {"object": n["object"], "background": n["background"]}}


def teacher_labels(teacher: Teacher, pairs: list) -> list:
    """The teacher's labels of each pair: its round-trip-consistent, in-view pixels and their flow."""
    out = []
    for p in pairs:
        t = teacher.targets(_image(p.src), _image(p.dst))
        out.append((t["valid"][0].cpu().numpy(), t["flow"][0].permute(1, 2, 0).cpu().numpy()))
    return out


def confident_predictions(pairs: list, weights: str) -> list:
    """Per pair the teacher's calibrated confidence [H, W] and flow [H, W, 2] (``predict`` with the teacher's
    settings: refined, the default's working size and calibration, no test-time rotations)."""
    model = load_as_default(weights)
    model.test_rotations = 1
    out = []
    for p in pairs:
        res = model.predict(p.src, p.dst)
        out.append((res.confidence[0].cpu().numpy(), res.flow[0].permute(1, 2, 0).cpu().numpy()))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", default=None, help="the teacher's network (default: the shipped one, as the run used)")
    ap.add_argument("--pairs", type=int, default=24)
    ap.add_argument("--round-trip", type=float, default=2.0, help="loss.distill_round_trip (px; the run's: 2)")
    ap.add_argument("--json")
    ap.add_argument("--by-confidence", type=float, nargs="*", default=[], metavar="TAU",
                    help="also: labels = the teacher's calibrated confidence >= TAU, for each TAU")
    args = ap.parse_args()
    weights = args.weights or str(bundled_weights())
    pairs = small_object_pairs(n=args.pairs)
    r = shares(pairs, teacher_labels(Teacher(weights, "cpu", args.round_trip), pairs))
    print(f"round trip <= {args.round_trip:g} px: object pixels labelled {100 * r['object_labelled']:.1f} %, of those within 2 px of the truth "
          f"{100 * r['object_labels_within_2px']:.1f} %; background pixels labelled {100 * r['background_labelled']:.1f} % "
          f"({r['pixels']['object']} object and {r['pixels']['background']} background pixels); of the wrong object labels "
          f"{100 * r['wrong_object_labels_following_the_background']:.1f} % follow the background (within 4 px of its median flow)")
    predictions = confident_predictions(pairs, weights) if args.by_confidence else []
    for tau in args.by_confidence:
        c = r.setdefault("by_confidence", {})[str(tau)] = shares(pairs, [(conf >= tau, flow) for conf, flow in predictions])
        print(f"confidence >= {tau:g}: object pixels labelled {100 * c['object_labelled']:.1f} %, of those within 2 px "
              f"{100 * c['object_labels_within_2px']:.1f} %; background pixels labelled {100 * c['background_labelled']:.1f} %")
    if args.json:
        Path(args.json).write_text(json.dumps(r, indent=1))


if __name__ == "__main__":
    main()

"""The network alone near zero motion, with and without its learned local update: the model card's identical pair
(tests/test_default_model.py's photo at 256x320) against itself and against a relit, a noisy and a blurred copy.
A diagnostic of why the updaters fail the card's identical-pair check (docs/training.md, "The local update near
zero motion"): if the updater only failed on a pair cleaner than any it was trained on, it would gain on the copies.
Usage:

    python benchmarks/training/default_updater_still/near_zero.py WEIGHTS.safetensors ... [--json OUT.json]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "tests"))
import doduo  # noqa: E402
from test_default_model import photo  # noqa: E402


def targets(img: np.ndarray) -> dict[str, np.ndarray]:
    """The identical pair's target and three copies changed in appearance only (uint8 [H, W, 3] each)."""
    noise = np.random.default_rng(0).normal(0.0, 4.0, img.shape)
    return {"identical": img,
            "gain 0.85": np.clip(img.astype(np.float32) * 0.85, 0, 255).astype(np.uint8),
            "noise 4": np.clip(img.astype(np.float32) + noise, 0, 255).astype(np.uint8),
            "blur 3x3": cv2.GaussianBlur(img, (3, 3), 0)}


def magnitudes(model, src: np.ndarray, dst: np.ndarray) -> dict[str, float]:
    """Mean |flow| (px) and the share within 1 px of the network alone, with its updater and without it."""
    updater, out = model.net.updater, {}
    try:
        for name, upd in (("with_updater", updater), ("without_updater", None)):
            model.net.updater = upd
            mag = np.linalg.norm(model.flow(src, dst)[0].numpy(), axis=0)  # [H, W] px; the truth is 0
            out[name] = {"mean_px": float(mag.mean()), "within_1": float((mag < 1.0).mean())}
    finally:
        model.net.updater = updater
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", nargs="+", help="weights files (one without an updater gives the same figures twice)")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    img, out = photo(), {}
    for path in args.weights:
        model = doduo.load(path, refine=None)
        out[path] = {name: magnitudes(model, img, dst) for name, dst in targets(img).items()}
        for name, r in out[path].items():
            a, b = r["with_updater"], r["without_updater"]
            print(f"{path} {name}: with the updater {a['mean_px']:.3f} px ({a['within_1']:.0%} within 1 px), "
                  f"without {b['mean_px']:.3f} px ({b['within_1']:.0%})", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

"""The model card's sanity checks measured for weights files: the values that ``tests/test_default_model.py``
bounds (its helpers, so the measurement is the test's), for the network alone (``refine=None``) and as the
default ships (refined by DIS, its working size and test-time rotations). Used before new default weights are
shipped, and to write the test's measured values when they are. Usage:

    python benchmarks/training/card_checks.py [WEIGHTS.safetensors ...] [--json OUT.json]   # default: the shipped file
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import doduo  # noqa: E402
from doduo.eval.stereo import evaluate_motorcycle  # noqa: E402
from doduo.loading import load_as_default  # noqa: E402
from doduo.pretrained import bundled_weights  # noqa: E402
from test_default_model import identity_flow, shift_errors, static_drifts  # noqa: E402


def checks(model) -> dict:
    """The card's figures for ``model``: identical pair, 8-px shifts, static camera, Motorcycle at 160x240."""
    ident = identity_flow(model)
    shifts = [float((shift_errors(model, dx, dy) < 1.0).mean()) for dx, dy in ((8, 0), (0, -8))]
    return {"identity_mean_px": float(ident.mean()), "identity_within_1": float((ident < 1.0).mean()),
            "shift_within_1_worst": min(shifts), "static_drift_max_px": max(static_drifts(model)),
            "motorcycle_160_epe_px": float(evaluate_motorcycle(model, (160, 240))["epe"])}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", nargs="*", help="weights files (default: the shipped one)")
    ap.add_argument("--json", help="also write the figures here")
    args = ap.parse_args()
    out = {}
    for path in args.weights or [str(bundled_weights())]:
        out[path] = {"network_alone": checks(doduo.load(path)),
                     "as_shipped": checks(load_as_default(path))}
        for kind, r in out[path].items():
            print(f"{path} {kind}: " + ", ".join(f"{k} {v:.3f}" for k, v in r.items()), flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()

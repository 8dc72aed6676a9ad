"""The model card's sanity checks measured for weights files: the values that ``tests/test_default_model.py``
bounds (its helpers, so the measurement is the test's), for the network alone (``refine=None``) and as the
default ships (refined by DIS, its working size and test-time rotations). Used before new default weights are
shipped, and to write the test's measured values when they are. Each file's figures are judged by the test's
bounds; ``--require`` exits with status 1 when a file fails one (so a shipping script stops there). Usage:

    python benchmarks/training/card_checks.py [WEIGHTS.safetensors ...] [--json OUT.json] [--require]   # default: the shipped file
"""
from __future__ import annotations

import argparse
import json
import operator
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tests"))
import doduo  # noqa: E402
from doduo.eval.stereo import evaluate_motorcycle  # noqa: E402
from doduo.loading import load_as_default  # noqa: E402
from doduo.pretrained import bundled_weights  # noqa: E402
import test_default_model as card  # noqa: E402
from test_default_model import identity_flow, shift_errors, static_drifts  # noqa: E402


def checks(model) -> dict:
    """The card's figures for ``model``: identical pair, 8-px shifts, static camera, Motorcycle at 160x240."""
    ident = identity_flow(model)
    shifts = [float((shift_errors(model, dx, dy) < 1.0).mean()) for dx, dy in ((8, 0), (0, -8))]
    return {"identity_mean_px": float(ident.mean()), "identity_within_1": float((ident < 1.0).mean()),
            "shift_within_1_worst": min(shifts), "static_drift_max_px": max(static_drifts(model)),
            "motorcycle_160_epe_px": float(evaluate_motorcycle(model, (160, 240))["epe"])}


# the bounds of tests/test_default_model.py: (model, figure, what it is, comparison, bound, unit)
BOUNDS = (
    ("network_alone", "identity_mean_px", "identical pair mean", "<", card.IDENTITY_MEAN_BOUND, " px"),
    ("network_alone", "shift_within_1_worst", "8-px shift within 1 px", ">", card.SHIFT_WITHIN_1_BOUND, ""),
    ("network_alone", "static_drift_max_px", "static drift", "<", card.STATIC_DRIFT_BOUND, " px"),
    ("network_alone", "motorcycle_160_epe_px", "Motorcycle 160x240 EPE", "<", card.EPE_MOTORCYCLE_160_BOUND, " px"),
    ("as_shipped", "identity_mean_px", "identical pair mean", "<", card.REFINED_IDENTITY_MEAN_BOUND, " px"),
    ("as_shipped", "identity_within_1", "identical pair within 1 px", ">=", card.REFINED_IDENTITY_WITHIN_1_BOUND, ""),
    ("as_shipped", "shift_within_1_worst", "8-px shift within 1 px", ">=", card.REFINED_SHIFT_WITHIN_1_BOUND, ""),
    ("as_shipped", "static_drift_max_px", "static drift", "<", card.STATIC_DRIFT_BOUND, " px"),
    ("as_shipped", "motorcycle_160_epe_px", "Motorcycle 160x240 EPE", "<", card.REFINED_EPE_MOTORCYCLE_160_BOUND, " px"),
)
PASSES = {"<": operator.lt, ">": operator.gt, ">=": operator.ge}


def failures(figures: dict) -> list[str]:
    """The bounds of tests/test_default_model.py that ``figures`` (``{"network_alone": checks(..), "as_shipped":
    checks(..)}``) breaks, one line each; empty when the file passes them all."""
    return [f"{model.replace('_', ' ')}: {what} {op} {bound:g}{unit} (measured {figures[model][key]:.3f})"
            for model, key, what, op, bound, unit in BOUNDS if not PASSES[op](figures[model][key], bound)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", nargs="*", help="weights files (default: the shipped one)")
    ap.add_argument("--json", help="also write the figures here")
    ap.add_argument("--require", action="store_true", help="exit with status 1 when a file fails a bound of the tests")
    args = ap.parse_args()
    out, failed = {}, []
    for path in args.weights or [str(bundled_weights())]:
        out[path] = {"network_alone": checks(doduo.load(path)),
                     "as_shipped": checks(load_as_default(path))}
        for kind, r in out[path].items():
            print(f"{path} {kind}: " + ", ".join(f"{k} {v:.3f}" for k, v in r.items()), flush=True)
        broken = failures(out[path])
        out[path]["fails"] = broken
        print(f"{path}: " + ("fails: " + "; ".join(broken) if broken else "passes the model card's sanity checks"), flush=True)
        failed += [path] if broken else []
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1))
    if args.require and failed:
        sys.exit(f"{len(failed)} of {len(out)} weights files fail the model card's sanity checks: {', '.join(failed)}")


if __name__ == "__main__":
    main()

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


def failures(figures: dict) -> list[str]:
    """The bounds of tests/test_default_model.py that ``figures`` (``{"network_alone": checks(..), "as_shipped":
    checks(..)}``) breaks, one line each; empty when the file passes them all."""
    net, ship = figures["network_alone"], figures["as_shipped"]
    bounds = [  # (figure, value, passes)
        ("network alone: identical pair mean < %.2f px" % card.IDENTITY_MEAN_BOUND, net["identity_mean_px"],
         net["identity_mean_px"] < card.IDENTITY_MEAN_BOUND),
        ("network alone: 8-px shift within 1 px > %.2f" % card.SHIFT_WITHIN_1_BOUND, net["shift_within_1_worst"],
         net["shift_within_1_worst"] > card.SHIFT_WITHIN_1_BOUND),
        ("network alone: static drift < %.1f px" % card.STATIC_DRIFT_BOUND, net["static_drift_max_px"],
         net["static_drift_max_px"] < card.STATIC_DRIFT_BOUND),
        ("network alone: Motorcycle 160x240 EPE < %.2f px" % card.EPE_MOTORCYCLE_160_BOUND, net["motorcycle_160_epe_px"],
         net["motorcycle_160_epe_px"] < card.EPE_MOTORCYCLE_160_BOUND),
        ("as shipped: identical pair mean < %.2f px" % card.REFINED_IDENTITY_MEAN_BOUND, ship["identity_mean_px"],
         ship["identity_mean_px"] < card.REFINED_IDENTITY_MEAN_BOUND),
        ("as shipped: identical pair within 1 px >= %.2f" % card.REFINED_IDENTITY_WITHIN_1_BOUND,
         ship["identity_within_1"], ship["identity_within_1"] >= card.REFINED_IDENTITY_WITHIN_1_BOUND),
        ("as shipped: 8-px shift within 1 px >= %.2f" % card.REFINED_SHIFT_WITHIN_1_BOUND, ship["shift_within_1_worst"],
         ship["shift_within_1_worst"] >= card.REFINED_SHIFT_WITHIN_1_BOUND),
        ("as shipped: static drift < %.1f px" % card.STATIC_DRIFT_BOUND, ship["static_drift_max_px"],
         ship["static_drift_max_px"] < card.STATIC_DRIFT_BOUND),
        ("as shipped: Motorcycle 160x240 EPE < %.2f px" % card.REFINED_EPE_MOTORCYCLE_160_BOUND,
         ship["motorcycle_160_epe_px"], ship["motorcycle_160_epe_px"] < card.REFINED_EPE_MOTORCYCLE_160_BOUND),
    ]
    return [f"{name} (measured {value:.3f})" for name, value, ok in bounds if not ok]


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

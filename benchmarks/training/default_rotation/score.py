"""Scores of wide-motion training candidates as the default ships (issue 23, item 2; the rule in
docs/training.md, "Wide motion for training", was written before the first candidate was scored).

Each candidate (the shipped network and weights files of `configs/default_rotation.yaml`'s run) is loaded as
the default ships: refined by DIS, at the default's working size, with its gated test-time rotations and the
shipped model's confidence calibration. Scored on the selection set (``score``) and on the rotated selection
set (``rotated_epe``) of ``benchmarks/rotation/select_test_rotations.py`` (held-out photos only), and for
information the network alone (``refine=None``, no rotations) on both. Usage:

    python benchmarks/training/default_rotation/score.py runs/default_rotation/snapshots/step_001000.safetensors \\
        runs/default_rotation/model.safetensors --json benchmarks/training/default_rotation/scores.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "rotation"))
import doduo  # noqa: E402
from doduo.loading import load_as_default  # noqa: E402
from doduo.pretrained import bundled_weights  # noqa: E402
from doduo.train.validate import (SELECTION_SIZE, pair_epe, selection_pairs, selection_scores,  # noqa: E402
                                  small_object_pairs, small_object_scores)
from select_test_rotations import MIN_GAIN, SCORE_SLACK, rotated_pairs  # noqa: E402


def scores(model, sel: dict, rot: list, small: "list | None" = None) -> dict:
    out = selection_scores(model, sel)
    errs = np.concatenate([pair_epe(model, p.src, p.dst, p.flow, p.valid) for p in rot])
    res = {"score": out["score"], "rotated_epe": float(errs.mean()), "rotated_within_8": float((errs < 8).mean())}
    if small is not None:
        res["small_object_epe"] = small_object_scores(model, small)["object_epe"]
    return res


def shipped_reference(path: str, size: tuple) -> dict:
    """The shipped network's scores from an earlier scores JSON (``--reference``: same code, sets and host),
    refused unless it was scored at ``size``."""
    earlier = json.loads(Path(path).read_text())
    if earlier["size"] != list(size):
        raise SystemExit(f"--reference {path} was scored at {earlier['size']}, not {list(size)}")
    return {**earlier["candidates"]["shipped"], "from": path}


def small_objects_kept(candidate: dict, ref: dict, slack: float = SCORE_SLACK) -> bool:
    """The condition every rule has had since "A small-object set" (docs/training.md): as shipped, the small-object
    EPE may grow by at most ``slack`` (results scored without that set pass)."""
    if "small_object_epe" not in ref or "small_object_epe" not in candidate:
        return True
    return candidate["small_object_epe"] <= ref["small_object_epe"] * (1 + slack)


def choose(results: dict, network_slack: "float | None" = None) -> str:
    """The rule: a candidate replaces the shipped network if, as shipped, its selection score grows by at most
    1 % and its rotated-set EPE is more than 5 % lower; among those, the lowest rotated-set EPE. With
    ``network_slack`` (the rule of "Wide motion, mixed with ordinary motion"), the network alone's selection
    score may also grow by at most that share."""
    ref, net = results["shipped"]["as_shipped"], results["shipped"]["network_alone"]
    ok = [k for k, r in results.items() if k != "shipped" and r["as_shipped"]["score"] <= ref["score"] * (1 + SCORE_SLACK)
          and r["as_shipped"]["rotated_epe"] < ref["rotated_epe"] * (1 - MIN_GAIN)
          and (network_slack is None or r["network_alone"]["score"] <= net["score"] * (1 + network_slack))
          and small_objects_kept(r["as_shipped"], ref)]
    return min(ok, key=lambda k: results[k]["as_shipped"]["rotated_epe"]) if ok else "shipped"


def choose_network(results: dict, slack: float = SCORE_SLACK, min_gain: float = 0.01) -> str:
    """The rule of "A long distillation run" (docs/training.md): a candidate replaces the shipped network if, as
    shipped, its selection score and its rotated-set EPE each grow by at most ``slack`` and the network alone's
    selection score is more than ``min_gain`` lower; among those, the lowest network-alone score."""
    ref, net = results["shipped"]["as_shipped"], results["shipped"]["network_alone"]
    ok = [k for k, r in results.items() if k != "shipped"
          and r["as_shipped"]["score"] <= ref["score"] * (1 + slack)
          and r["as_shipped"]["rotated_epe"] <= ref["rotated_epe"] * (1 + slack)
          and r["network_alone"]["score"] < net["score"] * (1 - min_gain)
          and small_objects_kept(r["as_shipped"], ref)]
    return min(ok, key=lambda k: results[k]["network_alone"]["score"]) if ok else "shipped"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", nargs="*", help="candidate weights files (the shipped network is always scored)")
    ap.add_argument("--json", required=True)
    ap.add_argument("--pairs", type=int, default=24, help="rotated selection pairs (default 24)")
    ap.add_argument("--selection-pairs", type=int, default=None)
    ap.add_argument("--size", type=int, nargs=2, default=SELECTION_SIZE, metavar=("H", "W"))
    ap.add_argument("--network-slack", type=float, default=None,
                    help="also bound the network alone's selection score growth by this share (e.g. 0.01)")
    ap.add_argument("--small-object-pairs", type=int, default=24,
                    help="pairs of the small-object set, scored as shipped (default 24)")
    ap.add_argument("--no-small-objects", action="store_true",
                    help="leave the small-object set out (the rules as they were before it)")
    ap.add_argument("--rule", choices=("rotation", "network"), default="rotation",
                    help="rotation: the wide-motion rules (choose); network: the long distillation run's rule "
                         "(choose_network)")
    ap.add_argument("--mode-seeking", nargs="+", default=None, metavar="RADIUS STEPS [SUPPORT]",
                    help="the candidates run with this mode seeking (doduo.models.mode_seeking); the shipped "
                         "reference runs without; pass the shipped file as a candidate to score it with")
    ap.add_argument("--reference", default=None,
                    help="take the shipped network's scores from this earlier scores JSON (same code, sets and host) "
                         "instead of scoring it again")
    args = ap.parse_args()
    size = tuple(args.size)
    seek = None
    if args.mode_seeking is not None:
        from doduo.models.mode_seeking import check_mode_seeking

        seek = check_mode_seeking((*map(int, args.mode_seeking[:2]), *args.mode_seeking[2:]))
    sel = selection_pairs(**({"n": args.selection_pairs} if args.selection_pairs else {}), size=size)
    rot = rotated_pairs(args.pairs, size)
    small = None if args.no_small_objects else small_object_pairs(n=args.small_object_pairs)
    results = {}
    if args.reference:
        results["shipped"] = shipped_reference(args.reference, size)
    suffix = "" if seek is None else f" + mode seeking {seek[0]},{seek[1]}" + ("" if seek[2] == "window" else f" on the {seek[2]}")
    todo = [] if args.reference else [("shipped", str(bundled_weights()))]
    for name, path in [*todo, *((w + suffix, w) for w in args.weights)]:  # named by their paths
        start = time.perf_counter()
        shipped, alone = load_as_default(path), doduo.load(path)
        if name != "shipped":
            shipped.net.mode_seeking = alone.net.mode_seeking = seek
        results[name] = {"path": path, "mode_seeking": None if name == "shipped" else seek,
                         "as_shipped": scores(shipped, sel, rot, small), "network_alone": scores(alone, sel, rot)}
        r = results[name]
        small_txt = f", small-object EPE {r['as_shipped']['small_object_epe']:.2f} px" if small is not None else ""
        print(f"{name}: as shipped score {r['as_shipped']['score']:.3f} px, rotated EPE {r['as_shipped']['rotated_epe']:.2f} px"
              f"{small_txt}; "
              f"network alone score {r['network_alone']['score']:.3f} px, rotated EPE {r['network_alone']['rotated_epe']:.2f} px "
              f"({time.perf_counter() - start:.0f} s)", flush=True)
    picked = choose(results, args.network_slack) if args.rule == "rotation" else choose_network(results)
    print(f"selected: {picked}")
    Path(args.json).write_text(json.dumps({"size": list(size), "rule": args.rule, "network_slack": args.network_slack,
                                           "candidates": results,
                                           "selected": picked}, indent=1))


if __name__ == "__main__":
    main()

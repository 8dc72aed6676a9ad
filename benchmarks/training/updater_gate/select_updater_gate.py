"""Gating the learned local update (docs/training.md, "Gating the local update"; the rule written before this ran):
each updater's weights at each gate (``LocalUpdater.min_update``, cells), scored as ``score.py --rule network`` scores
(as shipped and the network alone, against an earlier scores JSON for the shipped network) and by the model card's
sanity checks (``card_checks.py``), then chosen by that rule with the checks as a further condition. Usage:

    python benchmarks/training/updater_gate/select_updater_gate.py WEIGHTS.safetensors ... --gates 0.25 0.5 \\
        --reference benchmarks/training/mode_seeking/scores_6_8.json --json benchmarks/training/updater_gate/scores.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE.parent / "default_rotation")]
import doduo  # noqa: E402
from card_checks import checks, failures  # noqa: E402
from doduo.loading import load_as_default  # noqa: E402
from doduo.train.validate import SELECTION_SIZE, selection_pairs, small_object_pairs  # noqa: E402
from score import choose_network, rotated_pairs, scores, shipped_reference  # noqa: E402


def gated(model, gate: float):
    """``model`` with its updater's gate set (a ValueError if it has no updater)."""
    if model.net.updater is None:
        raise ValueError("these weights have no learned local update (model.updater: local) to gate")
    if gate < 0:
        raise ValueError(f"a gate is a length in cells, >= 0; got {gate}")
    model.net.updater.min_update = gate
    return model


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("weights", nargs="+", help="weights files with an updater")
    ap.add_argument("--gates", type=float, nargs="+", required=True, help="min_update values, cells")
    ap.add_argument("--reference", required=True, help="the shipped network's scores (a score.py JSON, same sets)")
    ap.add_argument("--json", required=True)
    ap.add_argument("--pairs", type=int, default=24, help="rotated selection pairs (the rule's: the default)")
    ap.add_argument("--selection-pairs", type=int, default=None, help="fewer for smoke runs")
    ap.add_argument("--small-object-pairs", type=int, default=24, help="the rule's: the default")
    ap.add_argument("--size", type=int, nargs=2, default=list(SELECTION_SIZE), metavar=("H", "W"), help="the rule's: the default")
    args = ap.parse_args()
    size = tuple(args.size)
    results = {"shipped": shipped_reference(args.reference, size)}
    sel = selection_pairs(**({"n": args.selection_pairs} if args.selection_pairs else {}), size=size)
    rot, small = rotated_pairs(args.pairs, size), small_object_pairs(n=args.small_object_pairs)
    for path in args.weights:
        shipped, alone = load_as_default(path), doduo.load(path)
        for gate in args.gates:
            start, name = time.perf_counter(), f"{path} gate {gate:g}"
            gated(shipped, gate), gated(alone, gate)
            card = {"network_alone": checks(alone), "as_shipped": checks(shipped)}
            r = results[name] = {"path": path, "min_update": gate, "as_shipped": scores(shipped, sel, rot, small),
                                 "network_alone": scores(alone, sel, rot), "card_checks": card, "fails": failures(card)}
            print(f"{name}: as shipped score {r['as_shipped']['score']:.3f} px, rotated EPE "
                  f"{r['as_shipped']['rotated_epe']:.2f} px, small-object EPE {r['as_shipped']['small_object_epe']:.2f} px; "
                  f"network alone score {r['network_alone']['score']:.3f} px; card checks: "
                  + ("; ".join(r["fails"]) or "pass") + f" ({time.perf_counter() - start:.0f} s)", flush=True)
    passing = {k: r for k, r in results.items() if not r.get("fails")}
    picked = choose_network(passing)
    print(f"selected: {picked}")
    Path(args.json).write_text(json.dumps({"size": list(size), "rule": "network + card checks", "candidates": results,
                                           "selected": picked}, indent=1))


if __name__ == "__main__":
    main()

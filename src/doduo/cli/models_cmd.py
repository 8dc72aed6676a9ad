"""`doduo models`: the registry and where each model's weights are."""
from __future__ import annotations

import argparse


def _run(args: argparse.Namespace) -> int:
    from doduo.hub import DEFAULT_MODEL, describe_weights, specs

    for s in specs():
        mark = " (default)" if s.name == DEFAULT_MODEL else ""
        refine = f"\n    refined by default: {s.refine} (doduo.load(..., refine=None) / --refine none: without)" if s.refine else ""
        print(f"{s.name}{mark}\n    {s.description}\n    weights: {describe_weights(s)}" + refine
              + (f"\n    licence: {s.license}" if s.license else ""))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("models", help="list registered models and their weights")
    p.set_defaults(func=_run)

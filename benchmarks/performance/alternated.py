"""The timing rule of the speed checks beside this file: contenders alternated round by round, each one's
best round kept (a quiet moment of a shared machine is the closest to its real speed)."""
from __future__ import annotations

import argparse
import time
from typing import Callable, Mapping, Optional, Sequence


def check_arguments(doc: str, argv: Optional[Sequence[str]] = None) -> argparse.Namespace:
    """The options every check here takes: --threads (torch CPU threads), --rounds, --size H W (working size)."""
    ap = argparse.ArgumentParser(description=doc.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--size", type=int, nargs=2, default=(192, 256), metavar=("H", "W"))
    return ap.parse_args(argv)


def best_alternated(contenders: Mapping[str, Callable[[], object]], rounds: int) -> dict[str, float]:
    """``{name: best wall seconds}`` over ``rounds`` rounds, each calling every contender once, in order."""
    best = {name: float("inf") for name in contenders}
    for _ in range(rounds):
        for name, fn in contenders.items():
            t = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t)
    return best

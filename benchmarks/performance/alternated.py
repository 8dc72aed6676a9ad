"""The timing rule of the speed checks beside this file: contenders alternated round by round, each one's
best round kept (a quiet moment of a shared machine is the closest to its real speed)."""
from __future__ import annotations

import time
from typing import Callable, Mapping


def best_alternated(contenders: Mapping[str, Callable[[], object]], rounds: int) -> dict[str, float]:
    """``{name: best wall seconds}`` over ``rounds`` rounds, each calling every contender once, in order."""
    best = {name: float("inf") for name in contenders}
    for _ in range(rounds):
        for name, fn in contenders.items():
            t = time.perf_counter()
            fn()
            best[name] = min(best[name], time.perf_counter() - t)
    return best

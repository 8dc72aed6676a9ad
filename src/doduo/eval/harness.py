"""The loop every multi-method benchmark runs: for each method, load it with its options, evaluate, time, fingerprint.

``doduo eval flow`` (:func:`doduo.eval.benchmarks.run_benchmarks`) and ``doduo eval manipulation``
(:func:`doduo.manipulation.bench.run_benchmark`) run their methods through :func:`run_methods`; what
a benchmark does with one loaded model is its own ``evaluate`` function.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Optional, Sequence

from .record import weights_entry

Loader = Callable[..., Any]  # (name, device=..., **options) -> model (or None for a pseudo-method such as the oracle)


def load_method(name: str, device: str = "cpu", **options) -> Any:
    """A correspondence model by registry name or weights file (:func:`doduo.load`), with ``options``."""
    import doduo

    return doduo.load(name, device=device, **options)


@dataclass
class MethodRun:
    """One method's pass through a benchmark.

    Attributes:
        name: the method as given (registry name, weights file or pseudo-method).
        label: its results key (``label(name, options)``, e.g. ``"doduo (bf16)"``).
        options: the :func:`doduo.load` options it was loaded with.
        result: what ``evaluate`` returned (None when skipped).
        seconds: wall time of ``evaluate`` (the load excluded).
        load_seconds: wall time of the load.
        weights: its :func:`doduo.eval.record.weights_entry` (weights file, sha256, loaded model's fingerprint).
        skipped: why it was not evaluated (its load raised one of ``skip``), else None.
    """

    name: str
    label: str
    options: dict = field(default_factory=dict)
    result: Any = None
    seconds: float = 0.0
    load_seconds: float = 0.0
    weights: dict = field(default_factory=dict)
    skipped: Optional[str] = None


def run_methods(methods: Sequence[str], evaluate: Callable[[str, Any], Any], device: str = "cpu",
                options: Optional[Mapping[str, dict]] = None, load: Loader = load_method,
                label: Callable[[str, Mapping[str, object]], str] = lambda name, opts: name,
                skip: tuple[type[BaseException], ...] = (), progress: Optional[Callable[[MethodRun], None]] = None) -> list[MethodRun]:
    """Load and evaluate every method in turn (one model in memory at a time).

    Args:
        methods: method names, in order.
        evaluate: ``(name, model) -> result`` of one method.
        device: torch device every method loads on.
        options: further load options per method name (``{"doduo": {"bf16": True}}``).
        load: ``(name, device=..., **options) -> model`` (default :func:`load_method`; a benchmark with
            pseudo-methods, e.g. an oracle, passes its own).
        label: the results key of a method and its options (default: the name).
        skip: exceptions of a failed load that skip the method (reported in :attr:`MethodRun.skipped`)
            instead of stopping the run.
        progress: called with each method's :class:`MethodRun` when it is done (evaluated or skipped).

    Raises:
        ValueError: two methods get the same label (their results would overwrite each other).
    """
    runs: list[MethodRun] = []
    for name in methods:
        opts = dict((options or {}).get(name, {}))
        run = MethodRun(name=name, label=label(name, opts), options=opts)
        if any(r.label == run.label for r in runs):
            raise ValueError(f"method {run.label!r} is given twice; give each method once")
        start = time.perf_counter()
        try:
            model = load(name, device=device, **opts)
        except skip as exc:
            run.skipped = f"{type(exc).__name__}: {exc}"
            runs.append(run)
            if progress:
                progress(run)
            continue
        run.load_seconds = round(time.perf_counter() - start, 2)
        run.weights = weights_entry(name, model)
        start = time.perf_counter()
        run.result = evaluate(name, model)
        run.seconds = round(time.perf_counter() - start, 1)
        runs.append(run)
        del model
        if progress:
            progress(run)
    return runs

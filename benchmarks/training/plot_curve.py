"""Quality vs training compute of the default model's stage 3: the selection score of every scored
weights file (a `doduo train validate --json` file) against stage-3 steps and CPU hours, and the
training synthetic EPE of every run. Runs branch from each other (B from A's step 1500, C from B's
final weights, D from C's, E from D's); steps and hours are counted along the branch that led to each file.

    .venv/bin/python benchmarks/training/plot_curve.py benchmarks/training/default_mixed_c/validation.json \
        -o benchmarks/training/default_mixed_c/curve.png
    .venv/bin/python benchmarks/training/plot_curve.py benchmarks/training/default_mixed/validation.json \
        --origin doduo -o benchmarks/training/default_mixed/curve.png   # runs A, B on the selection set before the split fix
"""
from __future__ import annotations

import argparse
import json
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from doduo.train.run_log import read_metrics  # noqa: E402

HERE = Path(__file__).parent


@dataclass(frozen=True)
class Run:
    """One stage-3 run: its metrics log, the run folder its files were scored from, where it branched."""

    metrics: Path
    folder: str  # prefix of the scored paths, e.g. "runs/default_mixed_b/"
    parent: Optional[str] = None  # the run it started from
    branch_step: int = 0  # the parent's step it started from


RUNS = {
    "A": Run(HERE / "default_mixed" / "metrics_a.csv", "runs/default_mixed/"),
    "B": Run(HERE / "default_mixed" / "metrics_b.csv", "runs/default_mixed_b/", "A", 1500),
    "C": Run(HERE / "default_mixed_c" / "metrics_c.csv", "runs/default_mixed_c/", "B", 2000),
    "D": Run(HERE / "default_mixed_d" / "metrics_d.csv", "runs/default_mixed_d/", "C", 1750),  # + convex upsampler
    "E": Run(HERE / "default_mixed_e" / "metrics_e.csv", "runs/default_mixed_e/", "D", 1500),
}
STAGE2 = "runs/default_stage2/model.safetensors"  # where run A starts


def cpu_hours(m: dict) -> tuple[np.ndarray, np.ndarray]:
    """(steps, cumulative hours of one CPU thread) of a metrics log (rows every log_every steps)."""
    steps, t = np.asarray(m["step"]), np.asarray(m["step_time"])
    return steps, np.cumsum(t * np.diff(np.concatenate([[0], steps]))) / 3600.0


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("validation", type=Path, nargs="+", help="`doduo train validate --json` outputs")
    p.add_argument("-o", "--out", type=Path, required=True, help="PNG to write")
    p.add_argument("--origin", default=STAGE2, help="the scored name that stands for stage 2, where run A starts "
                   "(default: %(default)s; `doduo` in the files scored while stage 2 was the default)")
    args = p.parse_args()
    val = {k: v for f in args.validation for k, v in json.loads(f.read_text()).items()}
    metrics = {name: read_metrics(run.metrics) for name, run in RUNS.items() if run.metrics.is_file()}
    logs = {name: cpu_hours(m) for name, m in metrics.items()}

    def origin(name: str) -> tuple[int, float]:
        """(stage-3 steps, CPU hours) at which run ``name`` starts."""
        run = RUNS[name]
        if run.parent is None:
            return 0, 0.0
        s0, h0 = origin(run.parent)
        steps, hours = logs[run.parent]
        return s0 + run.branch_step, h0 + float(np.interp(run.branch_step, steps, hours))

    pts: dict[str, list[tuple[int, float, float]]] = {name: [] for name in logs}
    for path, r in val.items():
        if path == args.origin:
            pts["A"].append((0, 0.0, r["score"]))
            continue
        for name, run in RUNS.items():
            if name in logs and path.startswith(run.folder):
                steps, hours = logs[name]
                found = re.search(r"step_(\d+)", path)
                step = int(found.group(1)) if found else int(steps.max())
                s0, h0 = origin(name)
                pts[name].append((s0 + step, h0 + float(np.interp(step, steps, hours, left=0.0)), r["score"]))
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    for name, p3 in pts.items():
        if not p3:
            continue
        x, hours, score = map(np.asarray, zip(*sorted(set(p3))))
        ax[0].plot(x, score, "o-", label=f"run {name}")
        for xi, hi, yi in zip(x, hours, score):
            ax[0].annotate(f"{hi:.1f} h", (xi, yi), textcoords="offset points", xytext=(2, 4), fontsize=6)
    ax[0].set_xlabel("steps after stage 2 (batch 2); labels: CPU hours (1 thread)")
    ax[0].set_ylabel("selection score (px, held-out photos)")
    ax[0].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    k = 25
    for name, m in metrics.items():
        e, st = np.asarray(m["flow_epe"]), np.asarray(m["step"])
        keep = np.isfinite(e)
        if keep.sum() >= k:
            ax[1].plot(st[keep][k - 1:] + origin(name)[0], np.convolve(e[keep], np.ones(k) / k, mode="valid"),
                       label=f"run {name}")
    ax[1].set_xlabel("steps after stage 2")
    ax[1].set_ylabel(f"training synthetic EPE (px, mean of {k} logged batches)")
    ax[1].grid(alpha=0.3)
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110)
    print(args.out)


if __name__ == "__main__":
    main()

"""Quality vs training compute of the default model's stage 3: the selection score of every snapshot
(validation.json from `doduo train-validate`) against stage-3 steps and CPU hours (run B branches
from run A's step 1500), and the training synthetic EPE of both runs.

    .venv/bin/python benchmarks/training/default_mixed/plot_curve.py   # writes curve.png beside this file
"""
from __future__ import annotations

import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from doduo.train.metrics import read_metrics  # noqa: E402

HERE = Path(__file__).parent
BRANCH = 1500  # run B starts from run A's step-1500 snapshot


def cpu_hours(m: dict) -> tuple[np.ndarray, np.ndarray]:
    """(steps, cumulative hours of one CPU thread) of a metrics log (rows every log_every steps)."""
    steps, t = np.asarray(m["step"]), np.asarray(m["step_time"])
    return steps, np.cumsum(t * np.diff(np.concatenate([[0], steps]))) / 3600.0


def main() -> None:
    val = json.loads((HERE / "validation.json").read_text())
    runs = {"A": read_metrics(HERE / "metrics_a.csv"), "B": read_metrics(HERE / "metrics_b.csv")}
    sa, ha = cpu_hours(runs["A"])
    sb, hb = cpu_hours(runs["B"])
    final = {"runs/default_mixed/model.safetensors": ("A", int(sa.max())), "runs/default_mixed_b/model.safetensors": ("B", int(sb.max()))}
    pts = {"A": [], "B": []}
    for name, r in val.items():
        if name == "doduo":
            run, step = "A", 0  # stage 2, where stage 3 starts
        elif name in final:
            run, step = final[name]
        else:
            found = re.search(r"step_(\d+)", name)
            if not found:
                continue
            run, step = ("B" if "default_mixed_b" in name else "A"), int(found.group(1))
        pts[run].append((step, r["score"]))
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.8))
    for run, p in pts.items():
        if not p:
            continue
        s, score = map(np.asarray, zip(*sorted(set(p))))
        if run == "A":
            x, hours = s, np.interp(s, sa, ha, left=0.0)
        else:
            x, hours = s + BRANCH, np.interp(BRANCH, sa, ha) + np.interp(s, sb, hb, left=0.0)
        ax[0].plot(x, score, "o-", label=f"run {run}")
        for xi, hi, yi in zip(x, hours, score):
            ax[0].annotate(f"{hi:.1f} h", (xi, yi), textcoords="offset points", xytext=(2, 4), fontsize=6)
    ax[0].set_xlabel("stage-3 steps (batch 2); labels: CPU hours (1 thread)")
    ax[0].set_ylabel("selection score (px, held-out photos)")
    ax[0].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    k = 25
    for run, m in runs.items():
        e, st = np.asarray(m["flow_epe"]), np.asarray(m["step"])
        keep = np.isfinite(e)
        off = BRANCH if run == "B" else 0
        if keep.sum() >= k:
            ax[1].plot(st[keep][k - 1:] + off, np.convolve(e[keep], np.ones(k) / k, mode="valid"), label=f"run {run}")
    ax[1].set_xlabel("stage-3 steps")
    ax[1].set_ylabel(f"training synthetic EPE (px, mean of {k} logged batches)")
    ax[1].grid(alpha=0.3)
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "curve.png", dpi=110)
    print(HERE / "curve.png")


if __name__ == "__main__":
    main()

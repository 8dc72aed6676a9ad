"""Quality vs training compute of the default model's stage 3: the selection score of every snapshot
(validation.json from `doduo train-validate`) and the training loss, against steps and CPU hours.

    .venv/bin/python docs/training/default_mixed/plot_curve.py   # writes curve.png beside this file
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


def main() -> None:
    val = json.loads((HERE / "validation.json").read_text())
    m = read_metrics(HERE / "metrics.csv")
    steps, t = np.asarray(m["step"]), np.asarray(m["step_time"])
    hours = np.cumsum(t * np.diff(np.concatenate([[0], steps]))) / 3600.0  # [rows] CPU hours (1 thread)
    pts = []
    for name, r in val.items():
        s = re.search(r"step_(\d+)", name)
        step = int(s.group(1)) if s else None
        if name == "doduo":
            step = 0  # the stage-2 weights this stage started from
        if step is not None:
            pts.append((step, r["score"], r["synthetic_epe"], r["shift_epe"]))
    pts.sort()
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    s, score, syn, shift = map(np.asarray, zip(*pts))
    at_h = np.interp(s, steps, hours, left=0.0)
    for y, lab in ((score, "selection score"), (syn, "synthetic EPE"), (shift, "shift EPE")):
        ax[0].plot(at_h, y, "o-", label=lab)
    ax[0].set_xlabel("CPU hours (1 thread) in stage 3")
    ax[0].set_ylabel("px, held-out photos")
    ax[0].grid(alpha=0.3)
    ax[0].legend(fontsize=8)
    e = np.asarray(m["flow_epe"])
    keep = np.isfinite(e)
    k = 25
    ax[1].plot(steps[keep][k - 1:], np.convolve(e[keep], np.ones(k) / k, mode="valid"), label=f"synthetic EPE (train, mean of {k} logs)")
    ax[1].set_xlabel("step")
    ax[1].grid(alpha=0.3)
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "curve.png", dpi=110)
    print(HERE / "curve.png")


if __name__ == "__main__":
    main()

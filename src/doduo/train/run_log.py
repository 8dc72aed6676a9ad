"""Metrics of a run: a CSV log (and TensorBoard when installed), and loss-curve plots."""
from __future__ import annotations

import csv
import os
from pathlib import Path
from typing import Optional, Sequence

from ..atomic import atomic_write


class MetricsLog:
    """Append rows of scalars to ``<run>/metrics.csv`` (header from the first row; resume-safe).

    Args:
        run_dir: the run folder.
        tensorboard: also write TensorBoard events when ``torch.utils.tensorboard`` imports.
    """

    def __init__(self, run_dir: str | os.PathLike, tensorboard: bool = True) -> None:
        self.path = Path(run_dir) / "metrics.csv"
        self.fields: Optional[list[str]] = None
        if self.path.is_file() and self.path.stat().st_size:
            with open(self.path, newline="") as fh:
                self.fields = next(csv.reader(fh), None)
        self.tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter

                self.tb = SummaryWriter(str(Path(run_dir) / "tb"))
            except Exception:  # tensorboard is optional
                self.tb = None

    def truncate_after(self, step: int) -> None:
        """Drop rows logged after ``step`` (they are recomputed when a run resumes)."""
        if not self.path.is_file() or self.fields is None:
            return
        with open(self.path, newline="") as fh:
            rows = [r for r in csv.DictReader(fh) if int(float(r["step"])) <= step]
        self._rewrite(rows)

    def _rewrite(self, rows: list[dict]) -> None:
        with atomic_write(self.path) as tmp, open(tmp, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=self.fields)
            w.writeheader()
            w.writerows(rows)

    def log(self, row: dict[str, Optional[float]]) -> None:
        """Append one row (must contain ``step``; ``None`` = not measured at this step, an empty cell)."""
        if self.fields is None:
            self.fields = list(row)
            with open(self.path, "w", newline="") as fh:
                csv.writer(fh).writerow(self.fields)
        with open(self.path, "a", newline="") as fh:
            csv.DictWriter(fh, fieldnames=self.fields, extrasaction="ignore").writerow(row)
        if self.tb is not None:
            for k, v in row.items():
                if k != "step" and v is not None:
                    self.tb.add_scalar(k, float(v), int(row["step"]))

    def close(self) -> None:
        if self.tb is not None:
            self.tb.close()


def read_metrics(path: str | os.PathLike) -> dict[str, list[float]]:
    """Columns of a ``metrics.csv`` as float lists, one value per row (NaN for an empty cell)."""
    with open(path, newline="") as fh:
        rows = list(csv.DictReader(fh))
    if not rows:
        raise ValueError(f"{path} has no rows")
    return {k: [float(r[k]) if r.get(k) not in (None, "") else float("nan") for r in rows] for k in rows[0]}


def plot_losses(csv_paths: Sequence[str | os.PathLike], out: str | os.PathLike,
                keys: Sequence[str] = ("loss", "photometric", "featuremetric", "distance_consistency"),
                smooth: int = 1) -> Path:
    """Plot loss curves of one or more runs to a PNG (one panel per key, one line per run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    fig, axes = plt.subplots(1, len(keys), figsize=(4 * len(keys), 3.2), squeeze=False)
    for p in csv_paths:
        m = read_metrics(p)
        label = Path(p).parent.name
        for ax, k in zip(axes[0], keys):
            if k not in m:
                continue
            y, x = np.asarray(m[k]), np.asarray(m["step"])
            keep = np.isfinite(y)  # a term logged only on some steps (synthetic vs video batches)
            x, y = x[keep], y[keep]
            if smooth > 1 and len(y) >= smooth:
                y = np.convolve(y, np.ones(smooth) / smooth, mode="valid")
            ax.plot(x[len(x) - len(y):], y, label=label)
    for ax, k in zip(axes[0], keys):
        ax.set_title(k)
        ax.set_xlabel("step")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out

"""The rows of the Table 2 ablations (each one switch away from ``paper``), what every row shares, and the
``doduo train run`` / ``doduo eval flow`` commands that make and score a row (see ``benchmarks/ablations.py``)."""
from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_INIT = "runs/default_stage2/model.safetensors"
SYNTHETIC_PHOTOS = ["/usr/share/backgrounds", "/usr/share/wallpapers"]

# Data / precision overrides shared by every training row (the same stream of fresh crops for all).
COMMON = ["data.crops_per_frame=0", "data.cache_dir=null", "model.prior_bf16=true", "data.frame_stride=1",
          "threads=1", "progress=false", "snapshot_every=0"]


@dataclass(frozen=True)
class Row:
    """One line of the table: a config file plus the overrides of its switch."""

    name: str
    label: str  # Table 2 wording
    config: Optional[str]  # relative to the repository; None = evaluation only (the init weights)
    switch: tuple[str, ...] = ()  # the overrides that make this row (beyond its config file)
    paper: bool = True  # a row of the paper's Table 2 (False: beyond the paper / reference)


ROWS: tuple[Row, ...] = (
    Row("paper", "full model (paper recipe)", "configs/default.yaml"),
    Row("no_visible_mask", "w/o visible-region mask", "configs/ablations/no_visible_mask.yaml"),
    Row("cycle_mask", "w cycle-consistency mask", "configs/ablations/cycle_mask.yaml"),
    Row("no_featuremetric", "w/o feature-metric loss", "configs/ablations/no_featuremetric.yaml"),
    Row("no_photometric", "w/o photometric loss", "configs/ablations/no_photometric.yaml"),
    Row("no_regularizer", "w/o flow regularizer", "configs/ablations/no_regularizer.yaml"),
    Row("smoothness", "w smoothness regularizer", "configs/ablations/smoothness.yaml"),
    Row("no_semantic_prior", "w/o semantic prior (dense)", "configs/ablations/no_semantic_prior.yaml"),
    Row("synthetic", "+ synthetic motion, ratio 0.8 (beyond the paper)", "configs/default.yaml",
        ("synthetic.ratio=0.8", "synthetic.photo_dirs=[" + ",".join(SYNTHETIC_PHOTOS) + "]"), paper=False),
    Row("init", "init weights, no training (reference)", None, paper=False),
)
ROW_NAMES = tuple(r.name for r in ROWS)
ROW_BY_NAME = {r.name: r for r in ROWS}


@dataclass
class Settings:
    """What every row shares."""

    steps: int = 300
    seed: int = 12345
    init: Optional[str] = DEFAULT_INIT
    runs: str = "runs/ablations"
    device: str = "cpu"
    checkpoint_every: int = 25
    extra: list[str] = field(default_factory=list)  # --set KEY=VALUE, applied to every training row

    def row_dir(self, row: Row) -> Path:
        return abs_path(self.runs) / row.name


def abs_path(p: str | os.PathLike) -> Path:
    """``p`` as an absolute path (a relative one is relative to the repository root)."""
    p = Path(p)
    return p if p.is_absolute() else ROOT / p


def rel_path(p: str | os.PathLike) -> str:
    """``p`` relative to the repository root when it lies inside it (commands run there)."""
    p = Path(os.path.abspath(p))
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def train_overrides(row: Row, s: Settings) -> list[str]:
    """Every ``key=value`` override of a training row, in order: shared data, budget, switch, --set."""
    if row.config is None:
        raise ValueError(f"row {row.name!r} is not trained")
    return [*COMMON, f"optim.steps={s.steps}", f"seed={s.seed}", f"model.init={s.init or 'none'}",
            f"device={s.device}", f"checkpoint_every={s.checkpoint_every}", f"out_dir={rel_path(s.row_dir(row))}",
            *row.switch, *s.extra]


def resolve(row: Row, s: Settings):
    """The row's resolved :class:`doduo.train.TrainConfig` (what ``doduo train run`` will run)."""
    from doduo.train import load_config

    return load_config(ROOT / row.config, train_overrides(row, s))


def config_diff(a: dict, b: dict, prefix: str = "") -> dict[str, tuple]:
    """``{dotted key: (a value, b value)}`` of every leaf that differs between two nested dicts."""
    out = {}
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out.update(config_diff(va, vb, f"{prefix}{k}."))
        elif va != vb:
            out[prefix + k] = (va, vb)
    return out


def doduo_command() -> list[str]:
    """The ``doduo`` command of this interpreter's environment (relative to the repository when inside)."""
    exe = Path(sys.executable).with_name("doduo")
    return [rel_path(exe)] if exe.is_file() else [rel_path(sys.executable), "-m", "doduo"]


def train_command(row: Row, s: Settings, resume: bool = False) -> list[str]:
    """The ``doduo train run`` command of a training row (``--resume``: continue its ``last.pt``)."""
    cmd = [*doduo_command(), "train", "run", row.config, *train_overrides(row, s)]
    return cmd + (["--resume"] if resume else [])


def eval_command(weights: Path, out: Path, quick: bool, device: str) -> list[str]:
    """The ``doduo eval flow`` command that scores a row's weights into ``out``."""
    return [*doduo_command(), "eval", "flow", "--methods", str(weights), "--json", str(out), "--device", device, "--quiet",
            *(["--quick"] if quick else [])]


def normalize(d):
    """``d`` as it reads back from JSON (tuples become lists), so stored and resolved configs compare equal."""
    return json.loads(json.dumps(d))


def fmt_diff(diff: dict, skip: tuple = ()) -> str:
    """A :func:`config_diff` as ``key=value, ...`` (the second config's values), leaving out ``skip``."""
    return ", ".join(f"{k}={json.dumps(b)}" for k, (a, b) in diff.items() if k not in skip)

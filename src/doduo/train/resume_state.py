"""The resume state of a training run (``last.pt``): trainable weights, optimizer, scheduler, step, RNG, data position.

Not an inference weights file (those are written by :mod:`doduo.train.release` through
:mod:`doduo.weights`): ``last.pt`` holds everything a run needs to continue where it stopped. It is
written to a temporary file in the same folder and moved into place with ``os.replace``, so a crash
or a kill while writing never leaves a truncated ``last.pt``. Files are read back with
``torch.load(weights_only=True)``; the weights go into the network through :func:`doduo.weights.load_into`.
"""
from __future__ import annotations

import os
import random
from pathlib import Path
from typing import Any, Optional

import numpy as np
import torch
from torch import nn

from ..atomic import atomic_write
from ..weights import PRIOR_PREFIX, load_into, trainable_state


class ResumeStateError(ValueError):
    """A ``last.pt`` that cannot be read or does not fit the run."""


CKPT_NAME = "last.pt"


def rng_state() -> dict[str, Any]:
    """RNG states of torch (CPU, CUDA), numpy and Python, as tensors / plain types."""
    state = {
        "torch": torch.get_rng_state(),
        "numpy": torch.from_numpy(np.frombuffer(np.random.get_state()[1].tobytes(), dtype=np.uint8).copy()),
        "numpy_pos": int(np.random.get_state()[2]),
        "python": torch.tensor(list(random.getstate()[1]), dtype=torch.int64),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict[str, Any]) -> None:
    """Restore :func:`rng_state`."""
    torch.set_rng_state(state["torch"])
    keys = np.frombuffer(state["numpy"].numpy().tobytes(), dtype=np.uint32)
    np.random.set_state(("MT19937", keys, state["numpy_pos"], 0, 0.0))
    random.setstate((3, tuple(int(v) for v in state["python"].tolist()), None))
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save_checkpoint(path: str | os.PathLike, net: nn.Module, optimizer: torch.optim.Optimizer, scheduler: Any,
                    step: int, data_position: int, extra: Optional[dict] = None) -> Path:
    """Write a checkpoint atomically (temp + ``os.replace``); returns its path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "step": int(step),
        "data_position": int(data_position),
        "model": trainable_state(net),
        "optimizer": optimizer.state_dict(),
        "scheduler": scheduler.state_dict(),
        "rng": rng_state(),
        "extra": extra or {},
    }
    with atomic_write(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_checkpoint(path: str | os.PathLike, net: nn.Module, optimizer: torch.optim.Optimizer, scheduler: Any) -> dict:
    """Restore a checkpoint into ``net`` / ``optimizer`` / ``scheduler`` and the RNGs; returns it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no checkpoint at {path}; start without --resume")
    ckpt = read_checkpoint(path)
    load_into(net, ckpt["model"], path, optional=(PRIOR_PREFIX,))  # every trainable tensor, names and shapes checked
    try:
        optimizer.load_state_dict(ckpt["optimizer"])
        scheduler.load_state_dict(ckpt["scheduler"])
        set_rng_state(ckpt["rng"])
    except (KeyError, ValueError, RuntimeError, TypeError) as exc:
        raise ResumeStateError(f"checkpoint {path}: its optimizer / scheduler / RNG state does not fit this run "
                              f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})") from None
    return ckpt


def read_checkpoint(path: str | os.PathLike) -> dict:
    """A training checkpoint (``torch.load(weights_only=True)``), its required entries checked; a damaged
    or foreign file raises :class:`ResumeStateError` naming it."""
    path = Path(path)
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - truncated file, foreign pickle, code in the file
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ResumeStateError(f"cannot read the training checkpoint {path} ({first}); it is damaged: restore it, "
                              "or start the run afresh (--overwrite)") from None
    need = ("step", "model", "optimizer", "scheduler", "rng")
    if not isinstance(ckpt, dict) or any(k not in ckpt for k in need) or not isinstance(ckpt["model"], dict):
        raise ResumeStateError(f"{path} is not a doduo training checkpoint (needs {', '.join(need)})")
    return ckpt

"""Releasing trained weights: a run's network -> ``.safetensors`` + sidecar ``.json`` (:mod:`doduo.weights`).

``doduo.load(path)`` reads what is written here. The frozen prior is not written: the loader rebuilds
it from its own weights (the metadata's ``prior`` names it). The training loop writes snapshots and
``model.safetensors`` with :func:`save_trained_weights`; ``doduo train release`` writes a run's
``last.pt`` or one of its snapshots with :func:`release_run`.
"""
from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path
from typing import Optional

import torch

from ..weights import PRIOR_PREFIX, WeightsMeta, load_into, read_weights, trainable_state, write_weights
from .config import TrainConfig, to_dict
from .network import build_network, config_meta


def steps_before(init: Optional[str]) -> int:
    """Training steps already in ``model.init`` (its ``trained_steps_total``, else its ``trained_steps``; 0 without)."""
    if not init:
        return 0
    _, meta = read_weights(init)
    return meta.total_steps()


def trained_weights_meta(cfg: TrainConfig, step: int, total_before: Optional[int] = None) -> WeightsMeta:
    """The metadata written with a run's weights after ``step`` optimizer steps.

    ``trained_steps`` counts this run's steps, ``trained_steps_total`` adds those of the weights it
    started from (``init``; ``total_before`` when that file does not record them), so a model
    trained in stages states its whole training.
    """
    before = steps_before(cfg.model.init) if total_before is None else int(total_before)
    return dataclasses.replace(config_meta(cfg), trained_steps=int(step), trained_steps_total=before + int(step))


def save_trained_weights(net: torch.nn.Module, cfg: TrainConfig, step: int, path: str | os.PathLike,
                         total_before: Optional[int] = None) -> Path:
    """Write ``path`` (.safetensors: the trainable tensors as float32) and its ``.json`` sidecar
    (metadata + the full training config); returns the weights path."""
    tensors = {k: v.detach().float() for k, v in trainable_state(net).items()}
    if not tensors:
        raise ValueError("the network has no trainable tensors to write")
    meta = trained_weights_meta(cfg, step, total_before)
    return write_weights(path, tensors, meta, sidecar_extra={"train_config": to_dict(cfg)})


def release_run(run: str | os.PathLike, out: str | os.PathLike, snapshot: Optional[str | os.PathLike] = None,
                steps_before: Optional[int] = None, net: Optional[torch.nn.Module] = None) -> Path:
    """Write a run folder's ``last.pt`` (or one of its ``snapshots/step_XXXXXX.safetensors``) as weights to ``out``.

    Args:
        run: the run folder (``config.yaml``, ``last.pt``, ``snapshots/``).
        out: the ``.safetensors`` path written (with its ``.json`` sidecar).
        snapshot: release this snapshot instead of the last checkpoint.
        steps_before: training steps already in ``model.init`` when that file does not record them
            (sets ``trained_steps_total``).
        net: the network to load into (default: built from the run's config).
    """
    from .config import load_config
    from .resume_state import read_checkpoint
    from .run_folder import config_record

    run = Path(run)
    record = config_record(run)
    if not record.is_file():
        raise FileNotFoundError(f"{run} is not a run folder (no {record.name})")
    cfg = load_config(record)
    if net is None:
        net, _ = build_network(cfg)
    if snapshot is not None:
        found = re.search(r"step_(\d+)", Path(snapshot).name)
        if not found:
            raise ValueError(f"{snapshot}: not a snapshot name (snapshots/step_XXXXXX.safetensors)")
        sd, _ = read_weights(snapshot)
        load_into(net, sd, snapshot, optional=(PRIOR_PREFIX,))
        step = int(found.group(1))
    else:
        ckpt = read_checkpoint(run / "last.pt")
        load_into(net, ckpt["model"], run / "last.pt", optional=(PRIOR_PREFIX,))  # every trainable tensor, or an error
        step = int(ckpt["step"])
    return save_trained_weights(net, cfg, step, out, total_before=steps_before)

"""Export trained weights: ``.safetensors`` (config in its metadata) + a sidecar ``.json`` config.

``doduo.load(path)`` reads either (see :mod:`doduo.checkpoint`). The frozen prior is not exported:
the loader rebuilds it from its own weights (``"prior"`` names it).
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Optional

import torch
from safetensors.torch import save_file

from ..atomic import atomic_write
from .checkpoint import trainable_state
from .config import TrainConfig, to_dict


def steps_before(init: Optional[str]) -> int:
    """Training steps already in ``model.init`` (its ``trained_steps_total``, else its ``trained_steps``; 0 without)."""
    if not init:
        return 0
    from ..checkpoint import read_weights

    _, config = read_weights(init)
    return int(config.get("trained_steps_total", config.get("trained_steps", 0)))


def model_config(cfg: TrainConfig, step: int) -> dict:
    """The model config written next to the weights.

    ``trained_steps`` counts this run's steps, ``trained_steps_total`` adds those of the weights it
    started from (``init``), so a model trained in stages states its whole training.
    """
    return {
        "format": "doduo-net/1",
        "prior": cfg.model.backbone if cfg.model.semantic_prior else None,
        "candidate_ratio": cfg.model.candidate_ratio,
        "upsampler": cfg.model.upsampler,
        "stride": 8,
        "input_multiple": 16,
        "trained_steps": int(step),
        "trained_steps_total": steps_before(cfg.model.init) + int(step),
        "init": cfg.model.init,
        "train_resolution": list(cfg.data.crop_size),
    }


def export_weights(net: torch.nn.Module, cfg: TrainConfig, step: int, path: str | os.PathLike,
                   extra: Optional[dict] = None) -> Path:
    """Write ``path`` (.safetensors) and ``path`` with suffix ``.json``; returns the weights path."""
    path = Path(path)
    if path.suffix != ".safetensors":
        raise ValueError(f"export path {path} must end with .safetensors")
    path.parent.mkdir(parents=True, exist_ok=True)
    config = {**model_config(cfg, step), **(extra or {})}
    tensors = {k: v.detach().float().cpu().contiguous() for k, v in trainable_state(net).items()}
    if not tensors:
        raise ValueError("the network has no trainable tensors to export")
    sidecar = path.with_suffix(".json")
    with atomic_write(sidecar) as tmp:
        tmp.write_text(json.dumps({**config, "train_config": to_dict(cfg)}, indent=2) + "\n")
    with atomic_write(path) as tmp:
        save_file(tensors, tmp, metadata={"doduo_config": json.dumps(config)})
    return path


def export_run(run: str | os.PathLike, out: str | os.PathLike, snapshot: Optional[str | os.PathLike] = None,
               steps_before: Optional[int] = None, net: Optional[torch.nn.Module] = None) -> Path:
    """Export a run folder's ``last.pt`` (or one of its ``snapshots/step_XXXXXX.safetensors``) to ``out``.

    Args:
        run: the run folder (``config.yaml``, ``last.pt``, ``snapshots/``).
        out: the ``.safetensors`` path written (with its ``.json`` sidecar).
        snapshot: export this snapshot instead of the last checkpoint.
        steps_before: training steps already in ``model.init`` when that file does not record them
            (sets ``trained_steps_total``).
        net: the network to load into (default: built from the run's config).
    """
    import re

    from ..checkpoint import load_into, read_weights
    from .checkpoint import read_checkpoint
    from .config import load_config
    from .run_folder import config_record

    run = Path(run)
    record = config_record(run)
    if not record.is_file():
        raise FileNotFoundError(f"{run} is not a run folder (no {record.name})")
    cfg = load_config(record)
    if net is None:
        from .trainer import build_network

        net, _ = build_network(cfg)
    if snapshot is not None:
        found = re.search(r"step_(\d+)", Path(snapshot).name)
        if not found:
            raise ValueError(f"{snapshot}: not a snapshot name (snapshots/step_XXXXXX.safetensors)")
        sd, _ = read_weights(snapshot)
        load_into(net, sd, snapshot, strict_prior=False)
        step = int(found.group(1))
    else:
        ckpt = read_checkpoint(run / "last.pt")
        load_into(net, ckpt["model"], run / "last.pt", strict_prior=False)  # every trainable tensor, or an error
        step = int(ckpt["step"])
    extra = None if steps_before is None else {"trained_steps_total": int(steps_before) + step}
    return export_weights(net, cfg, step, out, extra=extra)

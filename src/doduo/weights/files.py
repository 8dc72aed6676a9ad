"""Reading and writing Doduo weight files safely.

Accepted files:
* an official checkpoint: a torch file holding ``{"state_dict": ..., "cur_step", ...}``;
* a bare state dict (torch file);
* a ``.safetensors`` file written by :func:`write_weights` (``doduo train``, ``doduo train release``):
  its :class:`~doduo.weights.meta.WeightsMeta` in the ``doduo_config`` metadata and in a sidecar
  ``<file>.json`` (any accepted file may have a sidecar ``<file>.json`` or ``<stem>.json``).
Torch files are read with ``weights_only=True`` only: no code from a file is ever run.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Mapping, Optional

import torch

from ..atomic import atomic_write
from .meta import WeightsError, WeightsMeta
from .state import PathLike, map_official_keys


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def _read_safetensors(path: Path) -> tuple[dict[str, torch.Tensor], dict]:
    from safetensors import safe_open
    from safetensors.torch import load_file

    try:
        with safe_open(str(path), framework="pt") as f:
            meta = f.metadata() or {}
        sd = load_file(str(path))
    except Exception as exc:  # noqa: BLE001 - safetensors raises its own error types
        raise WeightsError(f"cannot read {path} as safetensors ({_first_line(exc)}): the file is damaged or not a "
                           "weights file; replace it (or delete a cached download and fetch it again)") from None
    config: dict = {}
    if "doduo_config" in meta:
        try:
            config = json.loads(meta["doduo_config"])
        except json.JSONDecodeError as exc:
            raise WeightsError(f"{path}: its doduo_config metadata is not JSON ({exc}); re-release the weights") from None
    return sd, config


def _read_torch(path: Path) -> tuple[dict[str, torch.Tensor], dict]:
    try:
        obj = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # noqa: BLE001 - corrupt file or pickled code
        raise WeightsError(f"cannot read {path} as a torch weights file (weights_only=True: {_first_line(exc)}); the "
                           "file is damaged, not a weights file or holds code: replace it (or delete a cached download "
                           "and fetch it again)") from None
    config: dict = {}
    if isinstance(obj, Mapping) and isinstance(obj.get("state_dict"), Mapping):
        obj = obj["state_dict"]
    if isinstance(obj, Mapping) and isinstance(obj.get("model"), Mapping) and not any(
            isinstance(v, torch.Tensor) for v in obj.values()):
        config = dict(obj.get("config") or {})
        obj = obj["model"]
    if not isinstance(obj, Mapping) or not all(isinstance(v, torch.Tensor) for v in obj.values()):
        raise WeightsError(f"{path}: expected a state dict or a checkpoint dict with 'state_dict'")
    return dict(obj), config


def _read_sidecar(path: Path) -> dict:
    for cand in (Path(str(path) + ".json"), path.with_suffix(".json")):
        if cand.is_file() and cand != path:
            try:
                return json.loads(cand.read_text())
            except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise WeightsError(f"cannot read the model config {cand} of {path}: {exc}; restore or delete it") from None
    return {}


def read_weights(path: PathLike) -> tuple[dict[str, torch.Tensor], WeightsMeta]:
    """Read a weights file -> (state dict under the official names, validated :class:`WeightsMeta`).

    Raises:
        FileNotFoundError: no file at ``path``.
        WeightsError: a damaged or foreign file, or invalid metadata (one line saying what to do).
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"weights file not found: {path}")
    sd, config = _read_safetensors(path) if path.suffix == ".safetensors" else _read_torch(path)
    if not config:
        config = _read_sidecar(path)
    if not isinstance(config, Mapping):
        raise WeightsError(f"{path}: the model config is not a mapping ({type(config).__name__})")
    sd = map_official_keys(sd)
    return sd, WeightsMeta.from_dict(config, sd, path)


def write_weights(path: PathLike, state_dict: Mapping[str, torch.Tensor], meta: WeightsMeta,
                  sidecar_extra: Optional[Mapping[str, Any]] = None) -> Path:
    """Write ``path`` (``.safetensors``, ``meta`` in its metadata) and its sidecar ``<stem>.json``, each atomically.

    Args:
        path: the weights file, ending with ``.safetensors``.
        state_dict: the tensors (copied to contiguous CPU tensors).
        meta: the file's metadata (:meth:`WeightsMeta.to_dict` goes into both files).
        sidecar_extra: further entries for the sidecar only (e.g. the full training config).

    Returns:
        ``path``. The sidecar is written first, so a weights file never lacks its sidecar.
    """
    from safetensors.torch import save_file

    path = Path(path)
    if path.suffix != ".safetensors":
        raise ValueError(f"weights path {path} must end with .safetensors")
    tensors = {k: v.detach().cpu().contiguous() for k, v in state_dict.items()}
    if not tensors:
        raise ValueError(f"no tensors to write to {path}")
    config = meta.to_dict()
    clash = sorted(set(sidecar_extra or {}) & set(config))
    if clash:
        raise ValueError(f"sidecar entries {clash} shadow metadata fields; put them in the WeightsMeta")
    try:
        metadata = json.dumps(config)
        sidecar = json.dumps({**config, **(sidecar_extra or {})}, indent=2) + "\n"
    except TypeError as exc:
        raise ValueError(f"the metadata of {path} is not JSON-serialisable ({exc})") from None
    with atomic_write(path.with_suffix(".json")) as tmp:
        tmp.write_text(sidecar)
    with atomic_write(path) as tmp:
        save_file(tensors, tmp, metadata={"doduo_config": metadata})
    return path

"""Cache of frozen semantic tokens (and built-in segments) per cropped frame.

The frozen backbone dominates CPU training cost, so its tokens can be computed once per cropped
frame (``data.crops_per_frame > 0`` makes crops repeat). Each entry is a ``.safetensors`` file whose
metadata holds the full key (backbone name, weights hash, clip, frame, crop, grid) and a SHA-256 of
the tensor bytes:

* an entry made with other backbone weights or another crop has another key -> a miss, never reused;
* the cache folder records the backbone and weights hash it was made with (``cache.json``); opening
  it with different weights raises :class:`StaleCacheError` instead of mixing features;
* a truncated or edited entry fails the checksum and raises :class:`CorruptCacheError` (the trainer
  then recomputes and overwrites it, with a warning).
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Optional

import torch
from safetensors import SafetensorError
from safetensors.torch import load_file, save_file
from torch import nn

from ..atomic import atomic_write


class StaleCacheError(RuntimeError):
    """The cache folder was made with another backbone / weights."""


class CorruptCacheError(RuntimeError):
    """An entry is unreadable or fails its checksum."""


def weights_hash(module: nn.Module) -> str:
    """SHA-256 (first 16 hex digits) over a module's state-dict names, shapes and bytes."""
    h = hashlib.sha256()
    for name, t in module.state_dict().items():
        h.update(name.encode())
        h.update(str(tuple(t.shape)).encode())
        h.update(t.detach().cpu().contiguous().view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()[:16]


def _digest(tensors: dict[str, torch.Tensor]) -> str:
    h = hashlib.sha256()
    for k in sorted(tensors):
        t = tensors[k].contiguous()
        h.update(k.encode())
        h.update(str(t.dtype).encode() + str(tuple(t.shape)).encode())
        h.update(t.view(torch.uint8).numpy().tobytes() if t.numel() else b"")
    return h.hexdigest()


class FeatureCache:
    """Token / segment cache folder for one backbone.

    Args:
        root: cache folder (created).
        backbone: backbone registry name.
        weights: :func:`weights_hash` of the backbone.
    """

    def __init__(self, root: str | os.PathLike, backbone: str, weights: str) -> None:
        self.root = Path(root)
        self.backbone, self.weights = backbone, weights
        self.root.mkdir(parents=True, exist_ok=True)
        info = self.root / "cache.json"
        want = {"backbone": backbone, "weights_hash": weights, "format": 1}
        if info.is_file():
            have = json.loads(info.read_text())
            if have != want:
                raise StaleCacheError(
                    f"feature cache {self.root} was made with {have}, not {want}; delete it or set data.cache_dir elsewhere")
        else:
            info.write_text(json.dumps(want))

    def full_key(self, key: str, grid: tuple[int, int]) -> str:
        return f"{self.backbone}|{self.weights}|{key}|grid={grid[0]}x{grid[1]}"

    def path(self, full_key: str) -> Path:
        digest = hashlib.sha1(full_key.encode()).hexdigest()
        return self.root / digest[:2] / f"{digest}.safetensors"

    def get(self, key: str, grid: tuple[int, int]) -> Optional[dict[str, torch.Tensor]]:
        """The tensors stored for ``key`` (``tokens`` [h*w, C], maybe ``segments`` [H, W]) or None.

        Raises:
            CorruptCacheError: the entry exists but is unreadable, for another key, or fails its checksum.
        """
        fk = self.full_key(key, grid)
        p = self.path(fk)
        if not p.is_file():
            return None
        try:
            tensors = load_file(p)
            with open(p, "rb") as fh:
                meta = _read_metadata(fh)
        except (SafetensorError, OSError, ValueError) as exc:
            raise CorruptCacheError(f"cache entry {p} unreadable ({exc})") from exc
        if meta.get("key") != fk:
            raise CorruptCacheError(f"cache entry {p} holds {meta.get('key')!r}, expected {fk!r}")
        if meta.get("sha256") != _digest(tensors):
            raise CorruptCacheError(f"cache entry {p} fails its checksum")
        return tensors

    def put(self, key: str, grid: tuple[int, int], tensors: dict[str, torch.Tensor]) -> None:
        """Store tensors atomically (temp file + rename)."""
        fk = self.full_key(key, grid)
        p = self.path(fk)
        tensors = {k: v.detach().cpu().contiguous() for k, v in tensors.items()}
        with atomic_write(p) as tmp:
            save_file(tensors, tmp, metadata={"key": fk, "sha256": _digest(tensors)})


def _read_metadata(fh) -> dict:
    """The ``__metadata__`` of a safetensors file (its JSON header)."""
    n = int.from_bytes(fh.read(8), "little")
    if n <= 0 or n > 100_000_000:
        raise ValueError("bad safetensors header")
    return json.loads(fh.read(n)).get("__metadata__", {}) or {}

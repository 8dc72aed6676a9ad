"""Content fingerprints of a run's inputs (weights and data), so resumed results are never mixed.

A resume record names its model and data file by path; a different checkpoint or data file put
at the same path must not be merged with the results of the old one. These digests go into the
record's config (:mod:`doduo.eval.resume`), so a changed file starts the run afresh; every benchmark
report names its weights and data by them too (:mod:`doduo.eval.record`).
"""
from __future__ import annotations

import hashlib
import os
from typing import Mapping, Sequence, Union

import numpy as np
import torch

from ..models.network import STRIDE


def file_sha256(path: Union[str, os.PathLike]) -> str:
    """SHA-256 of a file's bytes (streamed)."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def _update_tensor(h: "hashlib._Hash", name: str, t: torch.Tensor) -> None:
    t = t.detach().cpu().contiguous()
    h.update(f"{name}|{t.dtype}|{tuple(t.shape)}|".encode())
    h.update(t.reshape(-1).view(torch.uint8).numpy().tobytes())


def model_sha256(model: object) -> str:
    """SHA-256 of a model's class and weights (its ``net``'s state dict; weightless models: the class alone).

    A refinement stage's settings (``refiner``, ``refine_max_side``), a set working size (``max_side``,
    ``resolution``) and a coarse prior grid (``prior_stride``) are hashed too.
    """
    h = hashlib.sha256(f"{type(model).__module__}.{type(model).__qualname__}".encode())
    if getattr(model, "refiner", None) is not None:
        h.update(f"|refiner={model.refiner!r}|refine_max_side={model.refine_max_side}".encode())
    net = getattr(model, "net", None)
    if isinstance(net, torch.nn.Module):
        for name, t in net.state_dict().items():
            _update_tensor(h, name, t)
        if getattr(net, "prior_stride", STRIDE) != STRIDE:  # the prior on a coarser grid: other candidates, other results
            h.update(f"|prior_stride={net.prior_stride}".encode())
    for key in ("max_side", "resolution"):  # a set working size changes the results (unset: the input's own)
        value = getattr(model, key, None)
        if value is not None:
            h.update(f"|{key}={value}".encode())
    return h.hexdigest()


def _update_array(h: "hashlib._Hash", key: str, value: object) -> None:
    a = np.ascontiguousarray(np.asarray(value))
    h.update(f"{key}|{a.dtype}|{a.shape}|".encode())
    h.update(a.tobytes())


def data_sha256(data: Mapping[str, Mapping[str, object]]) -> str:
    """SHA-256 of an in-memory TAP-Vid dataset ``{name: {'video', 'points', 'occluded'}}``."""
    h = hashlib.sha256()
    for name, entry in data.items():
        h.update(f"{name}|".encode())
        for key in ("video", "points", "occluded"):
            _update_array(h, key, entry[key])
    return h.hexdigest()


def arrays_sha256(arrays: Sequence[object]) -> str:
    """SHA-256 of a sequence of arrays (dtype, shape and bytes of each, in order): other in-memory benchmark
    data, e.g. a stereo pair and its disparity, or every image and truth of a generated set."""
    h = hashlib.sha256()
    for i, a in enumerate(arrays):
        _update_array(h, str(i), a)
    return h.hexdigest()

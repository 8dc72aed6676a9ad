"""Putting tensors into a module: the one key-checked ``load_state_dict``, and the official key mapping.

Every load of weights into a network or a backbone goes through :func:`load_into`: names, shapes and
finiteness are checked first, and a misfit is one :class:`WeightsError` line naming the keys.
"""
from __future__ import annotations

import os
from typing import Mapping, Union

import torch
from torch import nn

from ..models.updater import UPDATER_PREFIX
from ..models.upsampler import UPSAMPLER_PREFIX
from .meta import WeightsError

PathLike = Union[str, os.PathLike]
PRIOR_PREFIX = "dino."  # the frozen semantic prior's tensors (rebuilt from its own weights, never trained)
KNOWN_ROOTS = ("unimatch.", PRIOR_PREFIX, UPSAMPLER_PREFIX, UPDATER_PREFIX)
WRAPPER_PREFIXES = ("module.", "model.", "net.", "doduo.", "_orig_mod.")


def map_official_keys(sd: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """Strip known wrapper prefixes (DDP ``module.``, hub wrappers ``model.``/``net.``, ``torch.compile``).

    Every key must end up under one of :data:`KNOWN_ROOTS`; anything else raises
    :class:`WeightsError` naming the first offending keys.
    """
    out: dict[str, torch.Tensor] = {}
    bad = []
    for key, value in sd.items():
        k = key
        while not k.startswith(KNOWN_ROOTS):
            for p in WRAPPER_PREFIXES:
                if k.startswith(p):
                    k = k[len(p):]
                    break
            else:
                break
        if not k.startswith(KNOWN_ROOTS):
            bad.append(key)
        out[k] = value
    if bad:
        raise WeightsError(f"unexpected keys {bad[:4]} (expected names under {', '.join(KNOWN_ROOTS)}): not a Doduo checkpoint")
    return out


def trainable_state(net: nn.Module, frozen_prefix: str = PRIOR_PREFIX) -> dict[str, torch.Tensor]:
    """The network's state dict without the frozen prior (rebuilt from its own weights at load)."""
    return {k: v for k, v in net.state_dict().items() if not k.startswith(frozen_prefix)}


def load_into(module: nn.Module, sd: Mapping[str, torch.Tensor], source: object, optional: tuple[str, ...] = (),
              target: str = "the Doduo network") -> None:
    """``module.load_state_dict(sd, strict=True)`` after checking names, shapes and finite values.

    Args:
        module: the network or backbone to fill.
        sd: the tensors, under ``module``'s own names.
        source: where ``sd`` came from (a path or a description), named in errors.
        optional: name prefixes whose tensors may be absent from ``sd``; those keep ``module``'s own
            values (the frozen prior ``"dino."`` when it comes from its own weights; a module added on
            top of trained weights, e.g. ``"upsampler."``, keeps its initialisation).
        target: what ``module`` is, for errors (e.g. a backbone name).

    Raises:
        WeightsError: one line naming missing, unexpected and misshapen keys, or non-finite tensors.
    """
    # a NaN or infinity makes the sum non-finite: one reduction per tensor, the exact test only where it fails
    broken = [k for k, v in sd.items() if v.is_floating_point() and not bool(torch.isfinite(v.sum()))
              and not bool(torch.isfinite(v).all())]
    if broken:
        raise WeightsError(f"{source}: tensor(s) {broken[:3]} ({len(broken)}) contain NaN or infinite values "
                           "(diverged training or a damaged file); use other weights")
    own = module.state_dict()
    missing = [k for k in own if k not in sd and not (optional and k.startswith(optional))]
    unexpected = [k for k in sd if k not in own]
    shape = [k for k in sd if k in own and tuple(sd[k].shape) != tuple(own[k].shape)]
    if missing or unexpected or shape:
        raise WeightsError(
            f"{source} does not fit {target}: missing {missing[:3]}{'...' if len(missing) > 3 else ''} "
            f"({len(missing)}), unexpected {unexpected[:3]} ({len(unexpected)}), wrong shape {shape[:3]} ({len(shape)}); "
            f"use weights made for {target}"
        )
    module.load_state_dict({**own, **sd}, strict=True)

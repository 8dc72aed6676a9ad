"""The training network: the one builder (:func:`doduo.weights.network.network_for`) given the metadata
of a training config, so a run trains, snapshots and releases the network that ``doduo.load`` rebuilds.

Its own module so that the trainer and the release step both import it without importing each other.
"""
from __future__ import annotations

from typing import Optional, Sequence

from torch import nn

from ..weights import WeightsMeta
from ..weights.network import network_for
from .config import TrainConfig


def config_meta(cfg: TrainConfig) -> WeightsMeta:
    """The architecture metadata of ``cfg.model`` (prior, candidate ratio, upsampler, updater) and its training crop,
    as its released weights state them (:func:`doduo.train.release.trained_weights_meta` adds the steps)."""
    return WeightsMeta(prior=cfg.model.backbone if cfg.model.semantic_prior else None,
                       candidate_ratio=cfg.model.candidate_ratio, upsampler=cfg.model.upsampler, updater=cfg.model.updater,
                       init=cfg.model.init,
                       train_resolution=tuple(cfg.data.crop_size))


def build_network(cfg: TrainConfig, backbone: Optional[nn.Module] = None) -> tuple[nn.Module, nn.Module]:
    """``(DoduoNet, frozen backbone)`` for ``cfg.model`` (the backbone is shared with the prior); with
    ``model.train_only``, tensors outside those name prefixes are frozen too (:func:`train_only`)."""
    from ..backbones import build_backbone

    backbone = backbone if backbone is not None else build_backbone(cfg.model.backbone)
    net = network_for(config_meta(cfg), backbone if cfg.model.semantic_prior else None, source="the training config")
    if cfg.model.init:
        from ..models.updater import UPDATER_PREFIX
        from ..models.upsampler import UPSAMPLER_PREFIX
        from ..weights import PRIOR_PREFIX, load_into, read_weights

        sd, _ = read_weights(cfg.model.init)  # the frozen prior comes from its own weights, not from init
        # a learned upsampler or updater added to weights trained without one starts as bilinear / the identity
        load_into(net, {k: v for k, v in sd.items() if not k.startswith(PRIOR_PREFIX)}, cfg.model.init,
                  optional=(PRIOR_PREFIX, UPSAMPLER_PREFIX, UPDATER_PREFIX))
    if cfg.model.train_only:
        train_only(net, cfg.model.train_only)
    return net, backbone


def train_only(net: nn.Module, prefixes: Sequence[str]) -> None:
    """Freeze every parameter of ``net`` whose name starts with none of ``prefixes``.

    Raises:
        ValueError: a prefix names no trainable parameter (a typo would otherwise train nothing).
    """
    names = [n for n, p in net.named_parameters() if p.requires_grad]
    for prefix in prefixes:
        if not any(n.startswith(prefix) for n in names):
            raise ValueError(f"model.train_only: no trainable parameter is named {prefix}...; "
                             f"prefixes of this network: {', '.join(sorted({n.split('.')[0] + '.' for n in names}))}")
    for name, p in net.named_parameters():
        if not name.startswith(tuple(prefixes)):
            p.requires_grad_(False)

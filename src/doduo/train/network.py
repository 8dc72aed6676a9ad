"""The training network: :class:`doduo.models.doduo_net.DoduoNet` built from a training config.

Its own module so that the trainer and the release step both import it without importing each other.
"""
from __future__ import annotations

from typing import Optional

from torch import nn

from .config import TrainConfig


def build_network(cfg: TrainConfig, backbone: Optional[nn.Module] = None) -> tuple[nn.Module, nn.Module]:
    """``(DoduoNet, frozen backbone)`` for ``cfg.model`` (the backbone is shared with the prior)."""
    from ..backbones import build_backbone
    from ..models.doduo_net import DoduoNet

    backbone = backbone if backbone is not None else build_backbone(cfg.model.backbone)
    net = DoduoNet(backbone if cfg.model.semantic_prior else None, candidate_ratio=cfg.model.candidate_ratio,
                   upsampler=cfg.model.upsampler)
    if cfg.model.init:
        from ..models.upsampler import UPSAMPLER_PREFIX
        from ..weights import PRIOR_PREFIX, load_into, read_weights

        sd, _ = read_weights(cfg.model.init)  # the frozen prior comes from its own weights, not from init
        load_into(net, {k: v for k, v in sd.items() if not k.startswith(PRIOR_PREFIX)}, cfg.model.init,
                  optional=(PRIOR_PREFIX, UPSAMPLER_PREFIX))  # a learned upsampler added to weights trained without one starts as bilinear
    return net, backbone

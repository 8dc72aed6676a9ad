"""The one network builder: the :class:`~doduo.models.doduo_net.DoduoNet` that a weights file's metadata
describes. ``doduo.load`` builds it from a file's :class:`WeightsMeta`, the trainer and the release step
from the metadata a training config gives (:func:`doduo.train.network.config_meta`)."""
from __future__ import annotations

from typing import Optional

from torch import nn

from ..models.doduo_net import DoduoNet
from .meta import WeightsError, WeightsMeta


def network_for(meta: WeightsMeta, prior: Optional[nn.Module] = None, prior_stride: int = 8,
                source: str = "weights") -> DoduoNet:
    """A freshly initialised network with ``meta``'s architecture (candidate ratio, upsampler, updater) around ``prior``.

    Args:
        meta: the metadata (``meta.prior`` names the backbone that ``prior`` must be; None: no prior).
        prior: the frozen semantic backbone (None when ``meta.prior`` is None).
        prior_stride: input pixels per semantic-prior token (8, the paper's, or 16).
        source: what ``meta`` came from, for the error message.

    Raises:
        WeightsError: the metadata and the prior disagree, or the metadata names an impossible network.
    """
    if (prior is None) != (meta.prior is None):
        raise WeightsError(f"{source}: the metadata names prior {meta.prior!r} but "
                           f"{'no' if prior is None else 'a'} prior backbone was given")
    try:
        return DoduoNet(prior, candidate_ratio=meta.candidate_ratio, upsampler=meta.upsampler, prior_stride=prior_stride,
                        updater=meta.updater)
    except ValueError as exc:
        raise WeightsError(f"{source}: {exc}") from None

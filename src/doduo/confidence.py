"""The confidence of a returned flow: per pixel (or query point), the probability that it is right.

``confidence`` is a calibrated probability that the source point is visible in the target *and*
the returned flow lands within :data:`TOLERANCE_PX` input pixels of the truth; ``visible`` is the
model's call on whether the point is visible in the target at all (not occluded, not out of view).
Both come from cues the pass already has, measured at the source point ``p`` with
``q = p + flow(p)`` its target (input pixels, pixel centres at integers, :mod:`doduo.conventions`):

* ``fb``: log(1 + |flow(p) + backward_flow(q)|), the forward-backward round-trip error;
* ``outside``: 1 when ``q`` leaves the target image;
* ``photo``: |n_src(p) - n_dst(q)| of locally normalised grey levels (robust to gain and bias);
* ``texture``: log of the local grey-level spread at ``p`` (flat regions are ambiguous);
* ``magnitude``: log(1 + |flow(p)|);
* ``peak``: the network's largest candidate probability at ``p`` (Doduo models only);
* ``step``: log(1 + |flow(p) - network_flow(p)|), how far a refinement moved the network's flow
  (refined models only).

A :class:`Calibration` maps them to the two probabilities by logistic regression. Its weights are
fitted per model on the selection set (held-out photos, exact flow; :mod:`doduo.train.validate`)
by ``benchmarks/confidence/calibrate.py`` and ship in ``doduo/weights/calibration/``; models
without their own use :func:`generic_calibration` (fitted on OpenCV DIS with the generic cues only).
"""
from __future__ import annotations

import functools
import json
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import NamedTuple, Optional, Sequence

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from .atomic import atomic_write
from .conventions import coords_grid, full_to_low_coords, outside_image, sample

TOLERANCE_PX = 2.0  # a flow counts as right within this many input pixels of the truth
GENERIC_CUES = ("fb", "outside", "photo", "texture", "magnitude")
CUES = GENERIC_CUES + ("peak", "step")
_WINDOW = 7  # px, side of the local window of the grey-level normalisation
_SPREAD_FLOOR = 0.02  # grey-level spread below which a region counts as flat


@dataclass(frozen=True)
class Calibration:
    """Logistic maps from cues to ``confidence`` and ``visible`` probabilities.

    Attributes:
        cues: names of the cues used, in the order of the weights (a subset of :data:`CUES`).
        weights, bias: logistic regression of P(visible and error <= ``tolerance_px``).
        visible_weights, visible_bias: logistic regression of P(visible).
        visible_threshold: a point is called visible when P(visible) exceeds it (chosen on the fitting set
            for the best balanced accuracy: most points are visible, so 0.5 would miss most occlusions).
        tolerance_px: the error bound the confidence refers to (input pixels).
        fitted_on: what the weights were fitted on, in words.
    """

    cues: tuple[str, ...]
    weights: tuple[float, ...]
    bias: float
    visible_weights: tuple[float, ...]
    visible_bias: float
    visible_threshold: float = 0.5
    tolerance_px: float = TOLERANCE_PX
    fitted_on: str = ""

    def __post_init__(self):
        unknown = [c for c in self.cues if c not in CUES]
        if unknown or len(self.weights) != len(self.cues) or len(self.visible_weights) != len(self.cues):
            raise ValueError(f"calibration: cues {self.cues} must be among {CUES} with one weight each "
                             f"(got {len(self.weights)} and {len(self.visible_weights)} weights)")
        if not 0 < self.visible_threshold < 1:
            raise ValueError(f"calibration: visible_threshold must be in (0, 1), got {self.visible_threshold}")

    def _logit(self, cues: dict[str, torch.Tensor], weights: Sequence[float], bias: float) -> torch.Tensor:
        missing = [c for c in self.cues if c not in cues]
        if missing:
            raise ValueError(f"this calibration needs the cues {missing}, which the model does not give; "
                             "use a calibration fitted for this model (benchmarks/confidence/calibrate.py)")
        z = torch.full_like(cues["fb"], float(bias))
        for c, wt in zip(self.cues, weights):
            z = z + float(wt) * cues[c]
        return z

    def confidence(self, cues: dict[str, torch.Tensor]) -> torch.Tensor:
        """P(visible and error <= ``tolerance_px``), same shape as each cue."""
        return torch.sigmoid(self._logit(cues, self.weights, self.bias))

    def visible_probability(self, cues: dict[str, torch.Tensor]) -> torch.Tensor:
        """P(the source point is visible in the target), same shape as each cue."""
        return torch.sigmoid(self._logit(cues, self.visible_weights, self.visible_bias))

    def visible(self, cues: dict[str, torch.Tensor]) -> torch.Tensor:
        """The visibility call: bool, P(visible) > ``visible_threshold``, same shape as each cue."""
        return self.visible_probability(cues) > self.visible_threshold

    def save(self, path: "str | Path") -> None:
        """Write as JSON (atomically: a killed fit never leaves a half-written file)."""
        with atomic_write(path) as tmp:
            tmp.write_text(json.dumps(asdict(self), indent=1) + "\n")

    @classmethod
    def from_json(cls, text: str) -> "Calibration":
        """Read the JSON that :meth:`save` writes."""
        d = json.loads(text)
        for k in ("cues", "weights", "visible_weights"):
            d[k] = tuple(d[k])
        return cls(**d)


@functools.lru_cache(maxsize=None)  # package data, read once (a Calibration is immutable); predict asks per call
def shipped_calibration(name: str) -> Optional[Calibration]:
    """The calibration shipped for model ``name`` (e.g. ``"doduo+dis"``, ``"dis"``), or None."""
    f = resources.files("doduo.weights").joinpath("calibration", f"{name}.json")
    return Calibration.from_json(f.read_text()) if f.is_file() else None


def generic_calibration() -> Calibration:
    """The calibration of models without their own: the generic cues, fitted on OpenCV DIS."""
    cal = shipped_calibration("generic")
    if cal is None:
        raise FileNotFoundError("doduo/weights/calibration/generic.json is missing: reinstall doduo")
    return cal


class Grey(NamedTuple):
    """An image's locally normalised grey levels and their local spread, each ``[B, 1, H, W]``."""

    levels: torch.Tensor
    spread: torch.Tensor


def normalised_grey(images: torch.Tensor) -> Grey:
    """:class:`Grey` of ``images`` [B, 3, H, W] in [0, 1] (mean and spread over a ``_WINDOW`` square)."""
    g = images.float().mean(1, keepdim=True)  # [B, 1, H, W]
    moments = _box_mean(torch.cat([g, g * g], 1))  # [B, 2, H, W]: local mean of g and of g^2
    mean = moments[:, :1]
    spread = (moments[:, 1:] - mean * mean).clamp_min(0).sqrt()
    return Grey(((g - mean) / (spread + _SPREAD_FLOOR)).clamp(-3, 3), spread)


def _box_mean(x: torch.Tensor) -> torch.Tensor:
    """The mean of ``x`` [B, C, H, W] over a ``_WINDOW`` square around each pixel, cut at the border.

    On the CPU: OpenCV's box filter (window sums, zeros outside) divided by the in-image window counts,
    about 9x faster than torch's pooling; elsewhere two 1-D ``avg_pool2d`` passes with
    ``count_include_pad=False``. The same values either way, to float rounding (tests/test_confidence.py).
    """
    pad = _WINDOW // 2
    if x.device.type != "cpu" or x.dtype != torch.float32:
        x = F.avg_pool2d(x, (1, _WINDOW), 1, (0, pad), count_include_pad=False)
        return F.avg_pool2d(x, (_WINDOW, 1), 1, (pad, 0), count_include_pad=False)
    b, c, h, w = x.shape

    def counts(n: int) -> np.ndarray:  # [n] pixels of each window along a side of n pixels
        i = np.arange(n)
        return (np.minimum(i + pad, n - 1) - np.maximum(i - pad, 0) + 1).astype(np.float32)

    inverse = 1.0 / np.outer(counts(h), counts(w))  # [H, W]
    planes = x.detach().reshape(b * c, h, w).contiguous().numpy()
    sums = [cv2.boxFilter(p, -1, (_WINDOW, _WINDOW), normalize=False, borderType=cv2.BORDER_CONSTANT) for p in planes]
    return torch.from_numpy(np.stack(sums) * inverse).view(b, c, h, w)


def _cues(fb: torch.Tensor, outside: torch.Tensor, photo: torch.Tensor, spread: torch.Tensor, flow_norm: torch.Tensor,
          peak: Optional[torch.Tensor], step: Optional[torch.Tensor]) -> dict[str, torch.Tensor]:
    """The cues from their raw measures (round-trip and flow lengths, grey-level difference and spread)."""
    cues = {"fb": torch.log1p(fb), "outside": outside.float(), "photo": photo,
            "texture": torch.log(spread + _SPREAD_FLOOR), "magnitude": torch.log1p(flow_norm)}
    if peak is not None:
        cues["peak"] = peak.float()
    if step is not None:
        cues["step"] = torch.log1p(step)
    return cues


def point_cues(src: Grey, dst: Grey, points: torch.Tensor, flow: torch.Tensor, round_trip: torch.Tensor,
               peak: Optional[torch.Tensor] = None, network_flow: Optional[torch.Tensor] = None) -> dict[str, torch.Tensor]:
    """The cues at source points.

    Args:
        src, dst: :func:`normalised_grey` of the images, at the size the flow is given in (input pixels).
        points: ``[B, N, 2]`` (x, y) source points.
        flow: ``[B, N, 2]`` the returned flow at the points.
        round_trip: ``[B, N, 2]`` flow(p) + backward_flow(p + flow(p)).
        peak: ``[B, N]`` the network's largest candidate probability at the points, or None.
        network_flow: ``[B, N, 2]`` the network's own flow at the points (before a refinement), or None.

    Returns:
        name -> ``[B, N]`` float32, the cues of :data:`CUES` that the inputs allow.
    """
    h, w = src.levels.shape[-2:]
    target = points + flow  # [B, N, 2]
    at_p = sample(torch.cat([src.levels, src.spread], 1), points, padding="border")  # [B, N, 2]
    photo = (at_p[..., 0] - sample(dst.levels, target, padding="border")[..., 0]).abs()
    step = None if network_flow is None else (flow - network_flow).norm(dim=-1)
    return _cues(round_trip.norm(dim=-1), outside_image(target, (h, w)), photo, at_p[..., 1], flow.norm(dim=-1), peak, step)


def dense_cues(src: Grey, dst: Grey, flow: torch.Tensor, backward: torch.Tensor,
               peak_cells: Optional[torch.Tensor] = None, network_cells: Optional[torch.Tensor] = None,
               stride: Sequence[float] = (1.0, 1.0)) -> dict[str, torch.Tensor]:
    """:func:`point_cues` at every pixel centre, each ``[B, H, W]`` (the same values, computed densely).

    Args:
        src, dst: :func:`normalised_grey` of the source and target images.
        flow, backward: ``[B, 2, H, W]`` forward (src -> dst) and backward (dst -> src) flow, input pixels.
        peak_cells: ``[B, h, w]`` the network's largest candidate probability per grid cell, or None.
        network_cells: ``[B, 2, h, w]`` the network's flow per grid cell (input pixels), or None.
        stride: input pixels per grid cell along (x, y).
    """
    b, _, h, w = flow.shape
    p = coords_grid(b, h, w, flow.device).permute(0, 2, 3, 1).reshape(b, h * w, 2)  # [B, HW, 2] pixel centres
    f = flow.permute(0, 2, 3, 1).reshape(b, h * w, 2)  # [B, HW, 2]
    target = p + f
    there = sample(torch.cat([backward.float(), dst.levels], 1), target, padding="border")  # [B, HW, 3]
    round_trip = (f + there[..., :2]).norm(dim=-1)  # [B, HW]
    photo = (src.levels.reshape(b, h * w) - there[..., 2]).abs()
    peak, network = _on_grid(p, peak_cells, network_cells, stride)
    step = None if network is None else (f - network).norm(dim=-1)
    cues = _cues(round_trip, outside_image(target, (h, w)), photo, src.spread.reshape(b, h * w), f.norm(dim=-1), peak, step)
    return {k: v.view(b, h, w) for k, v in cues.items()}


def pixel_cues(src: Grey, dst: Grey, flow: torch.Tensor, backward: torch.Tensor, pixels: torch.Tensor,
               peak_cells: Optional[torch.Tensor] = None, network_cells: Optional[torch.Tensor] = None,
               stride: Sequence[float] = (1.0, 1.0)) -> dict[str, torch.Tensor]:
    """:func:`dense_cues` at the pixel centres ``pixels`` [B, N, 2] only, each ``[B, N]`` (the same values).

    For callers that need a few points of a dense result (tracking): the flows are read at those
    pixels instead of judging every pixel. Arguments as :func:`dense_cues`.
    """
    f = sample(flow.float(), pixels, padding="border")  # [B, N, 2]: exact at pixel centres
    round_trip = f + sample(backward.float(), pixels + f, padding="border")  # [B, N, 2]
    return point_cues(src, dst, pixels, f, round_trip, *_on_grid(pixels, peak_cells, network_cells, stride))


def _on_grid(p: torch.Tensor, peak_cells: Optional[torch.Tensor], network_cells: Optional[torch.Tensor],
             stride: Sequence[float]) -> tuple[Optional[torch.Tensor], Optional[torch.Tensor]]:
    """At pixel centres ``p`` [B, N, 2]: the grid's peak probability [B, N] (nearest cell) and the network's
    flow [B, N, 2] (bilinear on the grid), each None without its grid."""
    if peak_cells is None and network_cells is None:
        return None, None
    grid_p = full_to_low_coords(p, p.new_tensor([float(stride[0]), float(stride[1])]))  # [B, N, 2] grid coordinates
    peak = network = None
    if peak_cells is not None:
        peak = sample(peak_cells[:, None].float(), grid_p, mode="nearest", padding="border")[..., 0]
    if network_cells is not None:
        network = sample(network_cells.float(), grid_p, padding="border")
    return peak, network

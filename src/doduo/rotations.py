"""Test-time rotations: the target tried at several in-plane rotations, the most confident answer kept per pixel.

A network trained on small rotations loses a camera roll of 45°: the semantic candidates are offered
but the flow does not land. Turning the *target* back by a guessed angle brings the motion into the
range the network knows. For each angle θ of ``model.test_rotations`` the model predicts both directions
between the source and the target turned by θ about its centre (the same canvas, zeros outside); the
flows are mapped back into the target's own pixels (:func:`unrotate`), each hypothesis is judged by the
model's calibrated confidence on the original pair (:mod:`doduo.confidence`), and the model keeps the
hypothesis it is most confident in — over the whole image (``rotation_choice="image"``: the highest mean
confidence) or pixel by pixel (``"pixel"``); θ = 0, the plain prediction, is always one of them.

Conventions (:mod:`doduo.conventions`): (x, y), pixel centres at integers; the turn maps a target
pixel q to ``c + A (q - c)`` with ``c`` the image centre and ``A`` the rotation by θ (counter-clockwise
on screen for θ > 0, image y pointing down).
"""
from __future__ import annotations

import math
from dataclasses import replace
from typing import Sequence

import torch

from .conventions import coords_grid, sample
from .results import FlowResult


def rotation_angles(n: int) -> tuple[float, ...]:
    """``n`` evenly spaced angles in degrees starting at 0 (``n`` = 1: none; 4: every 90°; 8: every 45°)."""
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise ValueError(f"test_rotations must be a positive integer (1 = none, 4 = every 90°, 8 = every 45°), got {n!r}")
    return tuple(360.0 * k / n for k in range(n))


def _turn(points: torch.Tensor, angle: float, size: Sequence[int]) -> torch.Tensor:
    """``points`` [..., 2] (x, y) turned by ``angle`` degrees about the centre of an image of ``size`` (H, W)."""
    h, w = size[0], size[1]
    c = points.new_tensor([(w - 1) / 2.0, (h - 1) / 2.0])
    t = math.radians(angle)
    cos, sin = math.cos(t), math.sin(t)
    d = points - c
    # image y points down: a turn that looks counter-clockwise on screen is (x, y) -> (x cos + y sin, -x sin + y cos)
    return c + torch.stack([d[..., 0] * cos + d[..., 1] * sin, -d[..., 0] * sin + d[..., 1] * cos], -1)


def rotate_image(x: torch.Tensor, angle: float) -> torch.Tensor:
    """``x`` [B, C, H, W] turned by ``angle`` degrees about its centre (same canvas, bilinear, zeros outside):
    the content at pixel q moves to :func:`_turn` (q)."""
    b, _, h, w = x.shape
    out_px = coords_grid(b, h, w, x.device).flatten(2).transpose(1, 2)  # [B, HW, 2] pixels of the turned image
    src_px = _turn(out_px, -angle, (h, w))  # where each came from
    return sample(x, src_px).transpose(1, 2).reshape(b, -1, h, w)


def unrotate(fwd: FlowResult, bwd: FlowResult, angle: float) -> tuple[FlowResult, FlowResult]:
    """Results of (source -> target turned by ``angle``) and back, as results of (source -> target) and back.

    Forward: a source pixel p lands at q' = p + f(p) in the turned target, at ``turn(q', -angle)`` in the
    target. Backward: a target pixel q is at q' = ``turn(q, angle)`` in the turned target, whose backward
    flow sends it to q' + b(q') (bilinear, border-clamped). The coarse flow (grid cells of the source) is
    mapped as the forward flow; the rest (peak probability, sizes) is kept.
    """
    b, _, h, w = fwd.flow.shape
    p = coords_grid(b, h, w, fwd.flow.device).flatten(2).transpose(1, 2)  # [B, HW, 2]
    f = fwd.flow.float().flatten(2).transpose(1, 2)  # [B, HW, 2]
    flow = (_turn(p + f, -angle, (h, w)) - p).transpose(1, 2).reshape(b, 2, h, w)
    q_turned = _turn(p, angle, (h, w))  # [B, HW, 2] target pixels in the turned target
    back = q_turned + sample(bwd.flow.float(), q_turned, padding="border") - p
    back = back.transpose(1, 2).reshape(b, 2, h, w)
    coarse = fwd.coarse_flow
    if coarse is not None:
        ch, cw = coarse.shape[-2:]
        sx, sy = fwd.stride
        cells = coords_grid(b, ch, cw, coarse.device).flatten(2).transpose(1, 2)  # [B, hw, 2] cell indices
        centres = (cells + 0.5) * cells.new_tensor([sx, sy]) - 0.5  # [B, hw, 2] input pixels
        c = coarse.float().flatten(2).transpose(1, 2)
        coarse = (_turn(centres + c, -angle, (h, w)) - centres).transpose(1, 2).reshape(b, 2, ch, cw)
    return replace(fwd, flow=flow, coarse_flow=coarse, matching=None, candidate_mask=None), replace(bwd, flow=back, coarse_flow=None,
                                                                                                      matching=None, candidate_mask=None)


ROTATION_CHOICES = ("image", "pixel")


def most_confident(results: Sequence[FlowResult], per: str = "image") -> FlowResult:
    """The flow, confidence and visibility of the judged result most confident over each image (``per="image"``:
    the highest mean confidence; ties: the earliest) or at each pixel (``per="pixel"``).

    The first result (the plain prediction) lends the rest (coarse flow, peak probability, sizes).
    """
    if per not in ROTATION_CHOICES:
        raise ValueError(f"rotation_choice must be one of {', '.join(ROTATION_CHOICES)}, got {per!r}")
    conf = torch.stack([r.confidence for r in results])  # [K, B, H, W]
    if per == "image":
        best = conf.flatten(2).mean(-1).argmax(0)[:, None, None].expand(conf.shape[1:])  # [B, H, W]: one per image
    else:
        best = conf.argmax(0)  # [B, H, W]
    flow = torch.stack([r.flow for r in results]).gather(0, best[None, :, None].expand(1, -1, 2, -1, -1))[0]
    visible = torch.stack([r.visible for r in results]).gather(0, best[None])[0]
    return replace(results[0], flow=flow, confidence=conf.gather(0, best[None])[0], visible=visible)

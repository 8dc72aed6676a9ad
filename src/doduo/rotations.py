"""Test-time rotations: the target tried at several in-plane rotations, the most confident answer kept per pixel.

A network trained on small rotations loses a camera roll of 45°: the semantic candidates are offered
but the flow does not land. Turning the *target* back by a guessed angle brings the motion into the
range the network knows. For each angle θ of ``model.test_rotations`` the model predicts both directions
between the source and the target turned by θ about its centre (the same canvas, zeros outside); the
flows are mapped back into the target's own pixels (:func:`unrotate`), each hypothesis is judged by the
model's calibrated confidence on the original pair (:mod:`doduo.confidence`), and the model keeps the
hypothesis it is most confident in — over the whole image (``rotation_choice="image"``: the highest mean
confidence) or pixel by pixel (``"pixel"``); θ = 0, the plain prediction, is always one of them. A gate
(``rotation_gate``) keeps the plain prediction of an image it is sure of (its mean confidence at every 8th
pixel, :func:`gate_confidence`, at least the gate) without trying the turns, and a margin (``rotation_margin``) asks a turned hypothesis to beat the plain one
by more than that.

Conventions (:mod:`doduo.conventions`): (x, y), pixel centres at integers; the turn maps a target
pixel q to ``c + A (q - c)`` with ``c`` the image centre and ``A`` the rotation by θ (counter-clockwise
on screen for θ > 0, image y pointing down).
"""
from __future__ import annotations

import math
import numbers
from dataclasses import replace
from typing import Optional, Sequence

import torch

from .confidence import Grey, normalised_grey
from .conventions import coords_grid, full_to_low_coords, low_to_full_coords, sample
from .io import ImageLike, to_pair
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
    flow sends it to q' + b(q') (bilinear, border-clamped). The coarse flows (grid cells) are mapped the same
    way, at the cells' centres; the rest (peak probability, sizes) is kept.
    """
    b, _, h, w = fwd.flow.shape
    p = coords_grid(b, h, w, fwd.flow.device).flatten(2).transpose(1, 2)  # [B, HW, 2]
    f = fwd.flow.float().flatten(2).transpose(1, 2)  # [B, HW, 2]
    flow = (_turn(p + f, -angle, (h, w)) - p).transpose(1, 2).reshape(b, 2, h, w)
    q_turned = _turn(p, angle, (h, w))  # [B, HW, 2] target pixels in the turned target
    back = q_turned + sample(bwd.flow.float(), q_turned, padding="border") - p
    back = back.transpose(1, 2).reshape(b, 2, h, w)
    coarse = back_coarse = None
    if fwd.coarse_flow is not None:
        centres, stride = _cell_centres(fwd)  # [B, hw, 2] input pixels
        c = fwd.coarse_flow.float().flatten(2).transpose(1, 2)
        coarse = (_turn(centres + c, -angle, (h, w)) - centres).transpose(1, 2).reshape(fwd.coarse_flow.shape)
    if bwd.coarse_flow is not None:  # a target cell's centre q sits at q' = turn(q) in the turned target's grid
        centres, stride = _cell_centres(bwd)  # [B, hw, 2] input pixels of the target
        turned = _turn(centres, angle, (h, w))  # [B, hw, 2]
        c = sample(bwd.coarse_flow.float(), full_to_low_coords(turned, stride), padding="border")  # [B, hw, 2]
        back_coarse = (turned + c - centres).transpose(1, 2).reshape(bwd.coarse_flow.shape)
    return (replace(fwd, flow=flow, coarse_flow=coarse, matching=None, candidate_mask=None),
            replace(bwd, flow=back, coarse_flow=back_coarse, matching=None, candidate_mask=None))


def _cell_centres(res: FlowResult) -> tuple[torch.Tensor, torch.Tensor]:
    """The centres ``[B, hw, 2]`` (input pixels, row-major) of ``res``'s coarse-flow cells, and its stride ``[2]``."""
    b, _, ch, cw = res.coarse_flow.shape
    stride = res.coarse_flow.new_tensor([float(res.stride[0]), float(res.stride[1])])
    cells = coords_grid(b, ch, cw, res.coarse_flow.device).flatten(2).transpose(1, 2)  # [B, hw, 2] cell indices
    return low_to_full_coords(cells, stride), stride


ROTATION_CHOICES = ("image", "pixel")


def most_confident(results: Sequence[FlowResult], per: str = "image", gate: Optional[float] = None,
                   margin: float = 0.0) -> FlowResult:
    """The flow, confidence and visibility of the judged result most confident over each image (``per="image"``:
    the highest mean confidence; ties: the earliest) or at each pixel (``per="pixel"``).

    The first result is the plain prediction: it lends the rest (coarse flow, peak probability, sizes), an
    image keeps it whole when its :func:`gate_confidence` is at least ``gate`` (None: no gate), and a turned
    hypothesis replaces it only where its confidence (mean or per pixel, as ``per``) exceeds the plain one's
    by more than ``margin``.
    """
    if per not in ROTATION_CHOICES:
        raise ValueError(f"rotation_choice must be one of {', '.join(ROTATION_CHOICES)}, got {per!r}")
    conf = torch.stack([r.confidence for r in results])  # [K, B, H, W]
    if per == "image":
        best = best_image(results, gate, margin)[:, None, None].expand(conf.shape[1:])  # [B, H, W]
    else:
        handicap = torch.zeros(len(results), 1, 1, 1, dtype=conf.dtype, device=conf.device)
        handicap[1:] = margin  # a turned hypothesis must beat the plain one by more than the margin
        best = (conf - handicap).argmax(0)  # [B, H, W]
        sure = plain_is_sure(gate_confidence(results[0].confidence), gate)  # [B]
        best = torch.where(sure[:, None, None], torch.zeros_like(best), best)
    flow = torch.stack([r.flow for r in results]).gather(0, best[None, :, None].expand(1, -1, 2, -1, -1))[0]
    visible = torch.stack([r.visible for r in results]).gather(0, best[None])[0]
    return replace(results[0], flow=flow, confidence=conf.gather(0, best[None])[0], visible=visible)


def best_image(results: Sequence[FlowResult], gate: Optional[float] = None, margin: float = 0.0) -> torch.Tensor:
    """``[B]`` long: the index of the judged result chosen for each image by :func:`most_confident`'s
    whole-image rule (the highest mean confidence, the turned ones handicapped by ``margin``; ties: the
    earliest; 0 where the gate finds the plain prediction sure)."""
    means = torch.stack([r.confidence.flatten(1).mean(-1) for r in results])  # [K, B]
    means[1:] -= margin
    best = means.argmax(0)  # [B]
    return torch.where(plain_is_sure(gate_confidence(results[0].confidence), gate), torch.zeros_like(best), best)


GATE_STRIDE = 8  # the gate reads the plain prediction's confidence at every 8th pixel in x and y


def gate_axis(n: int) -> torch.Tensor:
    """Indices of the pixels the gate reads along a side of ``n`` pixels: every :data:`GATE_STRIDE` th from
    ``GATE_STRIDE // 2`` (the middle pixel of a shorter side)."""
    return torch.arange(GATE_STRIDE // 2, n, GATE_STRIDE) if n > GATE_STRIDE // 2 else torch.tensor([n // 2])


def gate_pixels(h: int, w: int) -> torch.Tensor:
    """``[N, 2]`` (x, y) pixel centres the gate reads in an ``h`` x ``w`` image (row-major)."""
    ys, xs = torch.meshgrid(gate_axis(h).float(), gate_axis(w).float(), indexing="ij")
    return torch.stack([xs.reshape(-1), ys.reshape(-1)], -1)


def gate_confidence(confidence: torch.Tensor) -> torch.Tensor:
    """``[B]``: the mean of a dense confidence ``[B, H, W]`` at the :func:`gate_pixels` (what the gate compares;
    paths that judge only some pixels compute the confidence at those pixels and take its mean)."""
    h, w = confidence.shape[-2:]
    dev = confidence.device
    return confidence[:, gate_axis(h).to(dev)][:, :, gate_axis(w).to(dev)].flatten(1).mean(-1)


def plain_is_sure(mean_confidence: torch.Tensor, gate: Optional[float]) -> torch.Tensor:
    """``[B]`` bool: the images whose plain prediction's :func:`gate_confidence` ``[B]`` is at least ``gate``
    (all False when ``gate`` is None): their turned hypotheses are not needed."""
    return torch.zeros_like(mean_confidence, dtype=torch.bool) if gate is None else mean_confidence >= gate


def check_gate(gate: Optional[float], margin: float) -> None:
    """A ValueError unless ``gate`` is None or in [0, 1] and ``margin`` is in [0, 1]."""
    if gate is not None and (not isinstance(gate, numbers.Real) or not 0.0 <= gate <= 1.0):
        raise ValueError(f"rotation_gate must be None or a mean confidence in [0, 1], got {gate!r}")
    if not isinstance(margin, numbers.Real) or not 0.0 <= margin <= 1.0:
        raise ValueError(f"rotation_margin must be a confidence difference in [0, 1], got {margin!r}")


class TestTimeRotations:
    """The model side of test-time rotations, mixed into :class:`doduo.interface.CorrespondenceModel`: the gate's
    judgement of a plain prediction and the turned hypotheses, from the model's own passes and judgement
    (``_predict_bidirectional``, ``_judge``, ``_cues``, ``confidence_calibration``) and its settings
    ``test_rotations``, ``rotation_gate``, ``rotation_margin``."""

    def _sure(self, fwd: FlowResult, bwd: FlowResult, ga: Grey, gb: Grey) -> torch.Tensor:
        """``[B]`` bool: the gate (``rotation_gate``) finds the plain results ``fwd`` (``bwd``: their backward
        results; ``ga``, ``gb``: the images' grey levels) sure, judging them at the gate's pixels only
        (:func:`doduo.rotations.gate_confidence` of the dense judgement, to float rounding)."""
        check_gate(self.rotation_gate, self.rotation_margin)
        if self.rotation_gate is None:
            return torch.zeros(fwd.flow.shape[0], dtype=torch.bool)
        b, _, h, w = fwd.flow.shape
        pixels = gate_pixels(h, w).to(fwd.flow.device)[None].expand(b, -1, -1)  # [B, N, 2]
        conf = self.confidence_calibration.confidence(self._cues(fwd, bwd, ga, gb, pixels))  # [B, N]
        return plain_is_sure(conf.mean(-1), self.rotation_gate).cpu()

    def _hypotheses(self, a: torch.Tensor, b: torch.Tensor, fwd: FlowResult, bwd: FlowResult, ga: Grey,
                    gb: Grey) -> tuple[list[tuple[FlowResult, FlowResult]], list[FlowResult]]:
        """Every hypothesis of ``a`` -> ``b`` (input-size images; ``fwd``, ``bwd``: their plain results; ``ga``,
        ``gb``: their grey levels): the ``(forward, backward)`` results, plain then the target turned by each
        angle of ``test_rotations`` but 0 and mapped into ``b``'s own pixels (:func:`doduo.rotations.unrotate`),
        and the forward results judged (the backward ones are not)."""
        pairs = [(fwd, bwd), *(unrotate(*self._predict_bidirectional(a, rotate_image(b, angle)), angle)
                               for angle in rotation_angles(self.test_rotations)[1:])]
        return pairs, [self._judge(f, back, ga, gb, both=False)[0] for f, back in pairs]

    @torch.no_grad()
    def rotation_hypotheses(self, src: ImageLike, dst: ImageLike) -> list[FlowResult]:
        """Every hypothesis :meth:`predict` chooses among with ``test_rotations`` = N (gate or not): the plain
        prediction, then the target turned by 360/N, 2·360/N, ... degrees, each judged on the original pair and
        in the target's own pixels (for :func:`doduo.rotations.most_confident`, or to inspect them)."""
        a, b = to_pair(src, dst)
        fwd, bwd = self._predict_bidirectional(a, b)
        ga, gb = (normalised_grey(x.to(fwd.flow.device)) for x in (a, b))
        return self._hypotheses(a, b, fwd, bwd, ga, gb)[1]

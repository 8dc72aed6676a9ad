"""The user-facing correspondence interface shared by Doduo and every baseline.

A :class:`CorrespondenceModel` is a ``torch.nn.Module`` that takes images in any supported form
(see :mod:`doduo.io`), applies the resolution policy, calls the subclass's
:meth:`CorrespondenceModel.predict_batch` at the working resolution and maps the result back to
input pixels. Every method of the contract (``forward``/``flow``, ``predict``, ``match``,
``match_frames``, ``match_frames_with_backward``, ``match_from``, ``predict_bidirectional``) has a
correct generic default built on ``predict_batch``; Doduo overrides them with its fast paths.
Conventions: :mod:`doduo.conventions`.
"""
from __future__ import annotations

import numbers
from typing import Iterable, Iterator, Optional, Sequence

import torch
import torch.nn.functional as F
from torch import nn

from .checks import check_device, check_finite, check_frame_size, points_tensor, single_pair
from .confidence import Calibration, Grey, dense_cues, generic_calibration, normalised_grey, pixel_cues
from .conventions import nearest_pixel, sample
from .io import ImageLike, to_batch, to_pair
from .lookahead import Remembered
from .refine import Refiner, refine_result
from .rotations import TestTimeRotations, best_image, most_confident
from .results import FlowResult, MatchResult, sample_judgement
from .sizing import GrowingSide, SizePolicy

class CorrespondenceModel(SizePolicy, TestTimeRotations, nn.Module):
    """Base class (a ``torch.nn.Module``): input conversion, resolution policy and the whole contract.

    Subclasses implement :meth:`predict_batch`; everything else has a correct generic default.
    ``model(src, dst)`` (:meth:`forward`) is the dense flow, as :meth:`flow`. ``.to(device)``,
    ``.eval()``, ``.train()``, ``state_dict()`` (a wrapped network's tensors under ``net.``) and
    hooks behave as for any module; a model made by ``doduo.load`` is in eval mode, and
    :meth:`predict`, :meth:`flow` and the ``match*`` methods run under ``torch.no_grad`` in either mode.

    Args:
        multiple: the working size must be a multiple of this (16 for Doduo, 1 for OpenCV flows).
        resolution: optional fixed working resolution ``(H, W)``. When None, inputs whose sides are
            multiples of ``multiple`` run at their own size; others are resized to the nearest
            multiples (at least ``multiple``) and the flow is rescaled back to input pixels.
        max_side: when set (and ``resolution`` is None), inputs whose longer side exceeds it are
            downscaled so that it fits, keeping the aspect ratio; a :class:`~doduo.sizing.GrowingSide` makes the bound
            grow with large inputs.
        max_pixels: the pixel budget: when set (and ``resolution`` is None), inputs whose working
            size would exceed this many pixels are downscaled to fit, keeping the aspect ratio, with a
            :class:`~doduo.sizing.PixelBudgetWarning`. None or 0 = no budget (``doduo.load`` sets
            :data:`~doduo.sizing.DEFAULT_MAX_PIXELS`).

    The policy is held in the public attributes ``multiple``, ``resolution``, ``max_side`` and
    ``max_pixels`` (the network's working size), ``refiner`` (an optional refinement stage,
    :func:`doduo.refine.add_refinement`, run at :meth:`refine_size` before the flow is returned at the
    input size) and ``refine_max_side`` (a bound on that size); callers may change ``max_side`` and
    ``refine_max_side`` between calls (e.g. :func:`doduo.track.working_side`);
    ``device`` is where inputs are sent; ``name`` is the display name; ``calibration`` is the
    :class:`~doduo.confidence.Calibration` of the confidence (None: the generic one). ``min_pixels`` (a class or
    instance attribute, default 0) is the smallest working area: smaller inputs run upscaled to it
    (Doduo sets it so that every coarse cell keeps at least two semantic candidates).
    """

    name: str = "model"
    min_pixels: int = 0
    # True when match / match_from sample a result's coarse_flow (border clamping) rather than its dense flow
    matches_from_coarse_flow: bool = False

    def __init__(self, multiple: int = 1, resolution: Optional[Sequence[int]] = None, max_side: Optional[int] = None,
                 max_pixels: Optional[int] = None):
        super().__init__()
        self.multiple = int(multiple)
        self.resolution = tuple(int(r) for r in resolution) if resolution is not None else None
        if self.resolution is not None and (len(self.resolution) != 2 or any(r % self.multiple or r <= 0 for r in self.resolution)):
            raise ValueError(f"resolution must be (H, W) with positive multiples of {self.multiple}, got {resolution}")
        if max_side is not None and not isinstance(max_side, GrowingSide) and (
                not isinstance(max_side, numbers.Real) or not max_side > 0):
            raise ValueError(f"max_side must be a positive number, a GrowingSide or None, got {max_side!r}")
        if max_pixels is not None and (not isinstance(max_pixels, numbers.Real) or not max_pixels >= 0):
            raise ValueError(f"max_pixels must be a positive number, or 0 / None for no budget, got {max_pixels!r}")
        self.max_side = max_side
        self.max_pixels = int(max_pixels) if max_pixels else None
        self.device = torch.device("cpu")
        self.calibration: Optional[Calibration] = None  # None: the generic one (see confidence_calibration)
        self.refiner: Optional[Refiner] = None  # the refinement stage (doduo.refine.add_refinement), None: none
        self.refine_max_side: Optional[int] = None  # bound on the refinement's longer side (None: the input's)
        self.test_rotations = 1  # targets tried at this many rotations, most confident kept (doduo.rotations)
        self.rotation_choice = "image"  # ... over the whole image, or "pixel" by pixel
        self.rotation_gate: Optional[float] = None  # turns tried only for images less sure than this (None: always)
        self.rotation_margin = 0.0  # a turned hypothesis must beat the plain one's confidence by more than this
        self.train(False)  # an inference model: eval mode until a caller asks otherwise

    def extra_repr(self) -> str:
        stage = "" if self.refiner is None else f", refiner={self.refiner}, refine_max_side={self.refine_max_side}"
        stage += f", test_rotations={self.test_rotations}" if self.test_rotations > 1 else ""
        stage += f", rotation_gate={self.rotation_gate}, rotation_margin={self.rotation_margin}" if self.rotation_gate is not None else ""
        return (f"name={self.name!r}, multiple={self.multiple}, resolution={self.resolution}, max_side={self.max_side}, "
                f"max_pixels={self.max_pixels}, device={self.device}{stage}")

    # ----------------------------------------------------------------- to implement
    def predict_batch(self, src: torch.Tensor, dst: torch.Tensor, with_mask: bool = False) -> FlowResult:
        """Run at the working size: ``src``/``dst`` [B, 3, H, W] float in [0, 1] on ``self.device``."""
        raise NotImplementedError(f"{type(self).__name__} must implement predict_batch(src, dst, with_mask)")

    # ----------------------------------------------------------------- public API
    def forward(self, src: ImageLike, dst: ImageLike) -> torch.Tensor:
        """``model(src, dst)``: the dense flow ``[B, 2, H, W]`` in input pixels, equal to :meth:`flow`.

        Unlike :meth:`flow` it runs in the caller's grad mode (as any module's ``forward``): wrap it in
        ``torch.no_grad()`` for inference, or call :meth:`flow`. With ``test_rotations`` it is :meth:`flow`.
        """
        if self.test_rotations > 1:
            return self.flow(src, dst)
        return self._predict(src, dst).flow

    @torch.no_grad()
    def predict(self, src: ImageLike, dst: ImageLike, with_mask: bool = False, with_confidence: bool = True) -> FlowResult:
        """Full output in input pixels: flow, per-pixel ``confidence`` and ``visible``, coarse flow,
        optional candidate mask.

        The confidence needs the backward flow too (one batched pass for Doduo); ``with_confidence=False``
        skips it (``confidence`` and ``visible`` are then None), as :meth:`flow` does. With
        ``test_rotations`` > 1 the target is also tried turned (:mod:`doduo.rotations`: the most confident
        hypothesis is kept), unless the ``rotation_gate`` finds the plain prediction sure.
        """
        if not with_confidence and self.test_rotations == 1:
            return self._predict(src, dst, with_mask)
        a, b = to_pair(src, dst)
        if with_mask:
            fwd, bwd = self._predict(a, b, with_mask=True), self._predict(b, a)
        else:
            fwd, bwd = self._predict_bidirectional(a, b)
        ga, gb = (normalised_grey(x.to(fwd.flow.device)) for x in (a, b))  # once, for every hypothesis
        if self.test_rotations > 1 and not self._sure(fwd, bwd, ga, gb).all():
            _, judged = self._hypotheses(a, b, fwd, bwd, ga, gb)
            return most_confident(judged, self.rotation_choice, self.rotation_gate, self.rotation_margin)
        if not with_confidence:  # the gate found the plain prediction sure: the flow needs no judgement
            return fwd
        return self._judge(fwd, bwd, ga, gb, both=False)[0]  # the backward result is dropped: not judged

    def _predict(self, src: ImageLike, dst: ImageLike, with_mask: bool = False) -> FlowResult:
        """:meth:`predict` without the confidence, in the caller's grad mode."""
        a, b = to_pair(src, dst)
        hw = tuple(a.shape[-2:])
        a, b = self._to_stage(a, hw), self._to_stage(b, hw)
        return self._staged(self._network_predict(a, b, with_mask), a, b, hw)

    def _network_predict(self, a: torch.Tensor, b: torch.Tensor, with_mask: bool = False) -> FlowResult:
        """The network's result for ``a``, ``b`` [B, 3, H, W] (given at the stage size), in their pixels: the
        working size planned, :meth:`predict_batch` run there, the result mapped back."""
        h, w = a.shape[-2:]
        size = self.plan(h, w)
        a, b = self._resize(a, size).to(self.device), self._resize(b, size).to(self.device)
        res = self._rescale(self.predict_batch(a, b, with_mask=with_mask), (h, w), size)
        res.flow = check_finite(res.flow.float(), f"{self.name}'s flow")
        res.working_size = size
        return res

    def _to_stage(self, x: torch.Tensor, hw: tuple[int, int]) -> torch.Tensor:
        """``x`` [B, 3, *hw] at the stage size (:meth:`_stage_size`), on this model's device."""
        return self._resize(x, self._stage_size(*hw)).to(self.device)

    def _staged(self, res: FlowResult, a: torch.Tensor, b: torch.Tensor, hw: tuple[int, int]) -> FlowResult:
        """A network result of ``a`` -> ``b`` (stage-size images) through the refinement stage, when there is
        one, then mapped to input size ``hw``."""
        if self.refiner is not None:
            res = refine_result(self.refiner, res, a, b)
        return self._rescale(res, hw, tuple(a.shape[-2:]))

    def _rescale(self, res: FlowResult, hw: tuple[int, int], size: tuple[int, int]) -> FlowResult:
        """Map a result computed at working ``size`` back to input size ``hw`` (flow in input pixels)."""
        sx, sy = hw[1] / size[1], hw[0] / size[0]
        if (sx, sy) == (1.0, 1.0):
            return res
        s = torch.tensor([sx, sy], device=res.flow.device).view(1, 2, 1, 1)
        res.flow = F.interpolate(res.flow, size=hw, mode="bilinear", align_corners=False).mul_(s)
        if res.coarse_flow is not None:
            res.coarse_flow = res.coarse_flow * s
        res.stride = (res.stride[0] * sx, res.stride[1] * sy)
        return res

    def flow(self, src: ImageLike, dst: ImageLike) -> torch.Tensor:
        """Dense flow ``[B, 2, H, W]`` float32 in input pixels (x, y); ``target = source + flow``."""
        return self.predict(src, dst, with_confidence=False).flow

    # ----------------------------------------------------------------- confidence
    @property
    def confidence_calibration(self) -> Calibration:
        """The :class:`~doduo.confidence.Calibration` of this model's confidence: ``calibration`` when
        set (``doduo.load`` sets the one fitted for the model), else the generic one."""
        return self.calibration if self.calibration is not None else generic_calibration()

    def confidence_cues(self, fwd: FlowResult, bwd: FlowResult, a: torch.Tensor, b: torch.Tensor) -> dict[str, torch.Tensor]:
        """The cues (:func:`doduo.confidence.dense_cues`, each ``[B, H, W]``) of ``fwd`` (a -> b), given
        ``bwd`` (b -> a), input-size results of images ``a``, ``b`` [B, 3, H, W]; for fitting a calibration."""
        return self._cues(fwd, bwd, normalised_grey(a.to(fwd.flow.device)), normalised_grey(b.to(fwd.flow.device)))

    @staticmethod
    def _cues(res: FlowResult, other: FlowResult, src: Grey, dst: Grey,
              pixels: Optional[torch.Tensor] = None) -> dict[str, torch.Tensor]:
        """:meth:`confidence_cues` of ``res`` from the grey levels of its source and target: at every pixel
        (each ``[B, H, W]``), or only at the pixel centres ``pixels`` [B, N, 2] (each ``[B, N]``, the same values)."""
        refined = res.refine_size is not None and res.coarse_flow is not None
        grid = (res.peak_probability, res.coarse_flow if refined else None, res.stride)
        if pixels is None:
            return dense_cues(src, dst, res.flow, other.flow, *grid)
        return pixel_cues(src, dst, res.flow, other.flow, pixels, *grid)

    def _judged_match(self, res: FlowResult, other: FlowResult, src: Grey, dst: Grey, p: torch.Tensor) -> MatchResult:
        """The matches of points ``p`` [N, 2] in an unjudged input-size result ``res`` of one pair (``other``: its
        backward result), judged at each point's nearest pixel only: what :meth:`_judge` then :meth:`_match_from`
        give, without judging every pixel (tracking asks for a few points of a large frame)."""
        flow = res.flow[:1]
        dev = flow.device
        f = sample(flow, p[None].to(dev), mode="bilinear", padding="border")[0].cpu()  # [N, 2]
        cues = self._cues(res, other, src, dst, nearest_pixel(p, flow.shape[-2:])[None].to(dev))  # each [1, N]
        cal = self.confidence_calibration
        return MatchResult(points=p + f, confidence=cal.confidence(cues)[0].clamp(0, 1).cpu(), visible=cal.visible(cues)[0].cpu())

    def _judge(self, fwd: FlowResult, bwd: FlowResult, ga: Grey, gb: Grey, both: bool = True) -> tuple[FlowResult, FlowResult]:
        """``fwd`` (a -> b) and ``bwd`` (b -> a), input-size results, with their confidence and visibility
        set (``fwd``'s only when not ``both``); ``ga``, ``gb``: :func:`~doduo.confidence.normalised_grey` of
        the images, on the results' device (callers judging several results of one image compute it once)."""
        cal = self.confidence_calibration
        for res, other, src, dst in ((fwd, bwd, ga, gb), (bwd, fwd, gb, ga))[:2 if both else 1]:
            cues = self._cues(res, other, src, dst)
            res.confidence, res.visible = cal.confidence(cues), cal.visible(cues)
            res.tolerance_px = cal.tolerance_px
        return fwd, bwd

    @torch.no_grad()
    def predict_bidirectional(self, src: ImageLike, dst: ImageLike) -> tuple[FlowResult, FlowResult]:
        """Forward (src->dst) and backward (dst->src) results, in input pixels, each with its confidence.

        Doduo runs both in one batched pass (its transformer is symmetric in its two inputs), and its
        results also carry their ``matching``.
        """
        a, b = to_pair(src, dst)
        fwd, bwd = self._predict_bidirectional(a, b)
        return self._judge(fwd, bwd, *(normalised_grey(x.to(fwd.flow.device)) for x in (a, b)))

    def _predict_bidirectional(self, a: torch.Tensor, b: torch.Tensor) -> tuple[FlowResult, FlowResult]:
        """Both directions of input-size batches ``a``, ``b`` [B, 3, H, W], through the stage, without the confidence."""
        hw = tuple(a.shape[-2:])
        a, b = self._to_stage(a, hw), self._to_stage(b, hw)
        fwd, bwd = self._network_bidirectional(a, b)
        return self._staged(fwd, a, b, hw), self._staged(bwd, b, a, hw)

    def _network_bidirectional(self, a: torch.Tensor, b: torch.Tensor) -> tuple[FlowResult, FlowResult]:
        """The network's both directions of stage-size ``a``, ``b`` (the default runs :meth:`_network_predict`
        both ways; models override it with a shared pass)."""
        return self._network_predict(a, b), self._network_predict(b, a)

    @torch.no_grad()
    def predict_frames_bidirectional(self, query: ImageLike, frames: Iterable[ImageLike]) -> Iterator[tuple[FlowResult, FlowResult]]:
        """:meth:`predict_bidirectional` of ``query`` with every frame, in order (models reuse the query's work).

        Yields ``(forward, backward)`` per frame: query -> frame and frame -> query, in input pixels,
        each with its confidence. No test-time rotations here (each frame's plain prediction, both ways);
        :meth:`match_frames_with_backward` and :meth:`predict` try them.
        """
        q = single_pair(to_batch(query), "predict_frames_bidirectional")
        seen = self._checked_frames(frames, q, "predict_frames_bidirectional")
        grey_q = None
        for fwd, bwd in self._predict_frames_bidirectional(q, iter(seen)):
            if grey_q is None:  # the query's grey levels, once
                grey_q = normalised_grey(q.to(fwd.flow.device))
            yield self._judge(fwd, bwd, grey_q, normalised_grey(seen.pop().to(fwd.flow.device)))

    @staticmethod
    def _checked_frames(frames: Iterable[ImageLike], q: torch.Tensor, what: str) -> Remembered[torch.Tensor]:
        """``frames`` as checked single-image batches of query ``q``'s size, remembered until their result comes."""
        return Remembered(frames, lambda f: check_frame_size(single_pair(to_batch(f), what), q.shape[-2:]))

    def _predict_frames_bidirectional(self, q: torch.Tensor, frames: Iterator[torch.Tensor]) -> Iterator[tuple[FlowResult, FlowResult]]:
        """Both directions of query ``q`` [1, 3, H, W] with each checked frame, through the stage, without the confidence."""
        hw = tuple(q.shape[-2:])
        q = self._to_stage(q, hw)
        staged = Remembered(frames, lambda f: self._to_stage(check_frame_size(f, hw), hw))
        for fwd, bwd in self._network_frames_bidirectional(q, iter(staged)):
            frame = staged.pop()
            yield self._staged(fwd, q, frame, hw), self._staged(bwd, frame, q, hw)

    def _network_frames_bidirectional(self, q: torch.Tensor, frames: Iterator[torch.Tensor]) -> Iterator[tuple[FlowResult, FlowResult]]:
        """The network's both directions of stage-size query ``q`` with each frame (models reuse the query's work)."""
        for frame in frames:
            yield self._network_bidirectional(q, frame)

    @torch.no_grad()
    def match(self, src: ImageLike, dst: ImageLike, points) -> MatchResult:
        """Match query points [N, 2] (x, y, source pixels) -> target points [N, 2] and confidence [N].

        Points must lie in the source image; ``src`` and ``dst`` are single images (no batches).
        The default samples the dense flow; models with a coarse grid override :meth:`_match_pair`
        with a sparse path.
        """
        a, b = to_pair(src, dst)
        p = points_tensor(points, a.shape[-2:])
        return self._match_pair(single_pair(a), single_pair(b), p)

    def _match_pair(self, a: torch.Tensor, b: torch.Tensor, p: torch.Tensor) -> MatchResult:
        """:meth:`match` on checked inputs ([1, 3, H, W] each); points outside the image are clamped."""
        return self._match_from(self.predict(a, b), p)

    def match_frames_with_backward(self, query: ImageLike, frames: Iterable[ImageLike],
                                   points) -> Iterator[tuple[MatchResult, MatchResult]]:
        """``(forward, backward)`` matches per frame: ``points`` of ``query`` into the frame, and those
        predictions matched back into ``query`` (the forward-backward check).

        The default takes the forward matches from :meth:`match_frames` (which may read frames ahead)
        and runs :meth:`match` back per frame; Doduo overrides it with one network pass per pair. A model
        with a refinement stage takes both from its frames path (:meth:`_judged_frames`).
        """
        if self._frames_path_matches:
            yield from self._judged_frames(query, frames, points)
            return
        seen = Remembered(frames)
        own = type(self).match is CorrespondenceModel.match  # else a subclass's own match answers
        for fwd in self.match_frames(query, iter(seen), points):
            frame = seen.pop()
            if own:  # the predictions may lie outside the frame: matched back without the bounds check
                back_src, back_dst = to_pair(frame, query)
                yield fwd, self._match_pair(single_pair(back_src), single_pair(back_dst), fwd.points)
            else:
                yield fwd, self.match(frame, query, fwd.points)

    def match_frames(self, query: ImageLike, frames: Iterable[ImageLike], points) -> Iterator[MatchResult]:
        """:meth:`match` of ``points`` of ``query`` into every frame, in order (models reuse per-image work;
        a refinement stage's frames path gives the backward flow, a cue of the confidence, in the same pass)."""
        if self._frames_path_matches:
            yield from (there for there, _ in self._judged_frames(query, frames, points))
            return
        for frame in frames:  # each through match (with test_rotations: the turned targets too)
            yield self.match(query, frame, points)

    @property
    def _frames_path_matches(self) -> bool:
        """The frames paths' matches come from :meth:`_judged_frames` (a refinement stage)."""
        return self.refiner is not None

    @torch.no_grad()
    def _judged_frames(self, query: ImageLike, frames: Iterable[ImageLike], points) -> Iterator[tuple[MatchResult, MatchResult]]:
        """``(forward, backward)`` matches per frame from the frames path (Doduo: the query encoded once, one
        pass per frame for both directions), each judged at its nearest pixel only.

        The same matches as :meth:`predict` then :meth:`match_from` per frame: forward at the points, backward
        at the forward predictions, clamped to the border. With ``test_rotations`` a frame the gate does not
        find sure is also tried turned, the hypothesis chosen over the whole image (whatever ``rotation_choice``
        says: the backward matches need one hypothesis).
        """
        q = single_pair(to_batch(query), "match_frames_with_backward")
        p = points_tensor(points, q.shape[-2:])
        seen = self._checked_frames(frames, q, "match_frames_with_backward")
        grey_q = None
        for fwd, bwd in self._predict_frames_bidirectional(q, iter(seen)):
            if grey_q is None:  # the query's grey levels, once
                grey_q = normalised_grey(q.to(fwd.flow.device))
            frame = seen.pop()
            grey_f = normalised_grey(frame.to(fwd.flow.device))
            if self.test_rotations > 1 and not self._sure(fwd, bwd, grey_q, grey_f).all():
                pairs, judged = self._hypotheses(q, frame, fwd, bwd, grey_q, grey_f)
                fwd, bwd = pairs[int(best_image(judged, self.rotation_gate, self.rotation_margin)[0])]
            there = self._judged_match(fwd, bwd, grey_q, grey_f, p)
            yield there, self._judged_match(bwd, fwd, grey_f, grey_q, there.points)

    @torch.no_grad()
    def match_from(self, result: FlowResult, points) -> MatchResult:
        """The matches :meth:`match` gives, from a :meth:`predict` result of the same pair (no new pass).

        For writing several outputs of one pair (dense flow and sampled matches) from one network
        pass. The default samples the dense flow at the points, which must lie in the image.
        """
        return self._match_from(result, points_tensor(points, result.flow.shape[-2:]))

    def _match_from(self, result: FlowResult, p: torch.Tensor) -> MatchResult:
        """:meth:`match_from` without the bounds check (points outside are clamped to the border)."""
        flow = result.flow[:1]
        f = sample(flow, p[None].to(flow.device), mode="bilinear", padding="border")[0].cpu()  # [N, 2]
        conf, visible = sample_judgement(result, p)
        return MatchResult(points=p + f, confidence=conf, visible=visible)

    # ----------------------------------------------------------------- devices
    def to(self, *args, **kwargs) -> "CorrespondenceModel":
        """Move to a device as ``nn.Module.to`` does (returns self; :attr:`device` follows).

        An unavailable device raises a ValueError; dtypes other than float32 are refused (reduced
        precision is the ``bf16`` option of ``doduo.load``).
        """
        try:
            device, dtype, non_blocking, _ = torch._C._nn._parse_to(*args, **kwargs)
        except (RuntimeError, TypeError) as exc:
            if len(args) == 1 and not kwargs:
                check_device(args[0])  # raises its one-line ValueError
            raise ValueError(f"to() takes a device (e.g. 'cpu', 'cuda:0'): {str(exc).splitlines()[0]}") from None
        if dtype is not None and dtype != torch.float32:
            raise ValueError(f"{type(self).__name__} runs in float32, not {dtype}; for bfloat16 use doduo.load(..., bf16=True)")
        dev = self.device if device is None else check_device(device)
        super().to(dev, non_blocking=non_blocking)
        self.device = dev
        return self

    def cuda(self, device: "int | str | torch.device | None" = None) -> "CorrespondenceModel":
        """:meth:`to` a CUDA device (``device``: an index, or None for the current one)."""
        return self.to(torch.device("cuda", device) if isinstance(device, int) else (device or "cuda"))

    def cpu(self) -> "CorrespondenceModel":
        """:meth:`to` the CPU."""
        return self.to("cpu")

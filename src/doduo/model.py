"""`DoduoModel`: the user-facing wrapper around a flow network (resolution policy, sparse and video paths).

The wrapped network implements :class:`doduo.models.network.FlowNetwork`
(:class:`doduo.models.doduo_net.DoduoNet`, or :class:`doduo.models.semantic_flow.SemanticFlowNet`
for the DINO/DINOv2 soft-argmax baselines); it is registered as the submodule ``net``.
"""
from __future__ import annotations

import contextlib
import warnings
from typing import Iterable, Iterator, Optional, Sequence

import torch

from .conventions import full_to_low_coords, low_to_full_coords, nearest_pixel, sample
from .confidence import Grey, normalised_grey, point_cues
from .checks import check_finite, check_frame_size, points_tensor, single_pair
from .interface import CorrespondenceModel
from .results import FlowResult, MatchResult, sample_judgement
from .io import ImageLike, normalize, to_batch
from .models.matching import dense_mask_from, min_grid_cells
from .models.network import STRIDE, FlowNetwork, ImageState, NetOutput, check_network
from .models.mode_seeking import check_mode_seeking
from .precision import emulated_bf16, emulated_bf16_notice, resolve_bf16


class DoduoModel(CorrespondenceModel):
    """Doduo (or a semantic baseline) ready for inference.

    Args:
        net: the network, an ``nn.Module`` implementing :class:`~doduo.models.network.FlowNetwork`
            (checked here; eval mode is set here).
        name: display name.
        device: torch device.
        resolution: fixed working resolution (H, W), multiples of 16; None = the input size
            rounded to multiples of 16 (see :class:`doduo.interface.CorrespondenceModel`).
        max_side: downscale inputs whose longer side exceeds this (None = never).
        max_pixels: the pixel budget (see :class:`doduo.interface.CorrespondenceModel`; None = none).
        bf16: what runs under bfloat16 autocast (:data:`doduo.precision.BF16_MODES`), off (False) by default.
            ``True`` / ``"prior"``: the frozen semantic prior in bf16, the flow network and matching in fp32;
            ``"features"``: the CNN encoder and the feature transformer in bf16, the prior, matching and
            upsampler in fp32 (a Doduo network only); ``"all"``: everything autocast covers (faster, less exact);
            ``"auto"``: ``"features"`` where bf16 is native on the device, else fp32 (the refined default's
            choice, docs/performance.md). :attr:`bf16` is the mode that runs on the current device.
        frame_batch: how many target frames :meth:`match_frames` runs per batch.
        mode_seeking: ``(radius, steps)`` of mean shift from the network's soft-argmax flow to the nearest peak of
            its cost volume (:mod:`doduo.models.mode_seeking`; a Doduo network only), or None for the paper's flow
            (the default, also of ``doduo.load()``: radius 6 / 8 steps improved the selection set but failed three of
            its shipping conditions, docs/training.md, "Mode seeking on the cost volume").
    """

    net: FlowNetwork

    def __init__(self, net: FlowNetwork, name: str = "doduo", device: str = "cpu", resolution: Optional[Sequence[int]] = None,
                 max_side: Optional[int] = None, bf16: "bool | str" = False, frame_batch: int = 4,
                 max_pixels: Optional[int] = None, mode_seeking: Optional[tuple] = None):
        super().__init__(multiple=16, resolution=resolution, max_side=max_side, max_pixels=max_pixels)
        check_network(net)
        if mode_seeking is not None:
            check_mode_seeking(mode_seeking)
            if not hasattr(net, "mode_seeking"):
                raise ValueError(f"mode_seeking needs a Doduo network (its cost volume); {type(net).__name__} has none: "
                                 "leave mode_seeking out")
            net.mode_seeking = tuple(mode_seeking)
        self.net = net.eval()
        ratio = net.candidate_ratio
        has_prior = net.dino is not None
        self.min_pixels = STRIDE * STRIDE * min_grid_cells(ratio) if (ratio is not None and has_prior) else 0
        if self.resolution is not None and self.resolution[0] * self.resolution[1] < self.min_pixels:
            raise ValueError(f"resolution {self.resolution[0]}x{self.resolution[1]} is too small for candidate_ratio "
                             f"{ratio}: each 1/8 grid cell would keep a single candidate; use at least "
                             f"{self.min_pixels} pixels (e.g. {_square(self.min_pixels)})")
        if not isinstance(frame_batch, int) or frame_batch < 1:
            raise ValueError(f"frame_batch must be a positive integer, got {frame_batch!r}")
        self.name = name
        resolve_bf16(bf16, "cpu")  # a bad mode fails before the model moves
        if bf16 == "features" and not hasattr(net, "features_bf16"):
            raise ValueError(f"bf16='features' needs a Doduo network (CNN encoder + transformer); {type(net).__name__} "
                             "has none: use bf16=True or 'all'")
        self.bf16_request = bf16
        self.frame_batch = frame_batch
        self.to(device)
        if bf16 not in (False, "auto") and emulated_bf16(self.device):
            warnings.warn(emulated_bf16_notice("bf16") + "; drop bf16 (--bf16) for speed", stacklevel=2)

    def to(self, *args, **kwargs) -> "DoduoModel":
        """:meth:`CorrespondenceModel.to`, then the bf16 mode resolved for the new device (``"auto"``)."""
        super().to(*args, **kwargs)
        mode = resolve_bf16(self.bf16_request, self.device)
        has_features = hasattr(self.net, "features_bf16")
        self.bf16 = False if (mode == "features" and not has_features) else mode  # "auto" on a baseline: fp32
        if has_features:
            self.net.features_bf16 = self.bf16 == "features"
        return self

    def describe_sizes(self, h: int, w: int) -> str:
        """:meth:`CorrespondenceModel.describe_sizes`, with the bf16 mode when one runs (status lines)."""
        text = super().describe_sizes(h, w)
        return text if self.bf16 is False else f"{text}; bf16 {self.bf16}"

    def _autocast(self, part: str = "all"):
        """bf16 autocast for ``part`` ("prior" or "all") when the mode covers it, else a no-op."""
        on = self.bf16 == "all" or (self.bf16 == "prior" and part == "prior")
        if not on:
            return contextlib.nullcontext()
        return torch.autocast(device_type=self.device.type, dtype=torch.bfloat16)

    # ------------------------------------------------------------------ dense
    def _encode(self, x01: torch.Tensor) -> ImageState:
        x = normalize(x01)
        sem = None
        if self.bf16 == "prior":
            with self._autocast("prior"):
                sem = self.net.semantic(x)
            sem = None if sem is None else sem.float()
        with self._autocast():
            return self.net.encode_image(x, sem=sem)

    def _pair(self, a: ImageState, b: ImageState, upsample: bool) -> NetOutput:
        with self._autocast():
            return self.net.match_states(a, b, upsample)

    def predict_batch(self, src: torch.Tensor, dst: torch.Tensor, with_mask: bool = False) -> FlowResult:
        b = src.shape[0]
        both = self._encode(torch.cat([src, dst], 0))
        out = self._pair(both.take(0, b), both.take(b, 2 * b), upsample=True)
        return self._result(out, with_mask)

    def _result(self, out: NetOutput, with_mask: bool) -> FlowResult:
        mask = None
        if with_mask and out.matching.index is not None:
            h, w = out.flow_cells.shape[-2:]
            mask = dense_mask_from(out.matching, h * w)
        flow = check_finite(out.flow.float(), f"{self.name}'s flow")
        return FlowResult(flow=flow, coarse_flow=out.flow_cells.float() * STRIDE, peak_probability=out.prob_max.float(),
                          candidate_mask=mask, stride=(STRIDE, STRIDE), matching=out.matching)

    def _network_bidirectional(self, a: torch.Tensor, b: torch.Tensor) -> tuple[FlowResult, FlowResult]:
        """Forward (a->b) and backward (b->a) results from one batched call, in the pixels of ``a``, ``b``.

        Each result carries its sparse ``matching`` (candidate sets and probabilities on the grid).
        """
        h, w = a.shape[-2:]
        size = self.plan(h, w)
        a, b = self._resize(a, size).to(self.device), self._resize(b, size).to(self.device)
        both = self._encode(torch.cat([a, b], 0))  # one encoder batch, as predict_batch
        n = a.shape[0]
        return self._both_ways(both.take(0, n), both.take(n, 2 * n), (h, w), size)

    def _both_ways(self, sa: ImageState, sb: ImageState, hw: tuple[int, int], size: tuple[int, int]) -> tuple[FlowResult, FlowResult]:
        """Forward and backward results of two encoded images at working ``size``, in input pixels of size ``hw``."""
        with self._autocast():
            fwd, bwd = self.net.match_states(sa, sb, upsample=True, bidirectional=True)
        results = tuple(self._rescale(self._result(o, False), hw, size) for o in (fwd, bwd))
        for r in results:
            r.working_size = size
        return results

    def _network_frames_bidirectional(self, q: torch.Tensor, frames: Iterator[torch.Tensor]) -> Iterator[tuple[FlowResult, FlowResult]]:
        """Both directions of query ``q`` [1, 3, H, W] with each frame; the query is encoded once and the
        frames run ``frame_batch`` at a time (frames are read that far ahead).

        Equal (to float rounding) to :meth:`_network_bidirectional` per frame.
        """
        h, w = q.shape[-2:]
        size = self.plan(h, w)
        qs = self._encode(self._resize(q, size).to(self.device))
        pending: list[torch.Tensor] = []

        def flush() -> Iterator[tuple[FlowResult, FlowResult]]:  # frame_batch frames per network call
            batch = torch.cat(pending, 0)
            pending.clear()
            fwd, bwd = self._both_ways(qs.expand(batch.shape[0]), self._encode(batch), (h, w), size)
            yield from zip(fwd.split(), bwd.split())

        for frame in frames:
            pending.append(self._resize(check_frame_size(frame, (h, w)), size).to(self.device))
            if len(pending) >= self.frame_batch:
                yield from flush()
        if pending:
            yield from flush()

    # ------------------------------------------------------------------ sparse
    def _sparse(self, out: NetOutput, p_work: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Flow [B, N, 2] (working pixels) and peak probability [B, N] at working-resolution points [B, N, 2].

        From the 1/8 flow (equal to sampling the bilinear full-resolution flow), or from the
        full-resolution flow when the network has a learned upsampler (``out.flow`` then set).
        """
        q = full_to_low_coords(p_work, STRIDE)  # [B, N, 2] grid coordinates
        if out.flow is not None:
            f = sample(out.flow.float(), p_work, mode="bilinear", padding="border")  # [B, N, 2]
        else:
            f = sample(out.flow_cells.float(), q, mode="bilinear", padding="border") * STRIDE  # [B, N, 2]
        conf = sample(out.prob_max[:, None].float(), q, mode="nearest", padding="border")[..., 0]  # [B, N]
        return check_finite(f, f"{self.name}'s flow"), conf

    def _points_to_work(self, p: torch.Tensor, hw: tuple[int, int], size: tuple[int, int]) -> torch.Tensor:
        """Input-pixel points [N, 2] -> working-resolution pixels (an input pixel spans size/hw working pixels)."""
        return low_to_full_coords(p, p.new_tensor([size[1] / hw[1], size[0] / hw[0]]))  # [N, 2]

    @torch.no_grad()
    def _match_pair(self, a: torch.Tensor, b: torch.Tensor, p: torch.Tensor) -> MatchResult:
        """Sparse path of :meth:`match`: the flow at the query points from the 1/8 flow, no full-resolution flow.

        Exactly equals sampling :meth:`flow` at integer pixels (bilinear x8 upsampling with
        ``align_corners=False`` is bilinear sampling of the coarse flow with border clamping). With a
        refinement stage: the refined dense flow's (the generic path).
        """
        if self._beyond_network:
            return super()._match_pair(a, b, p)
        return next(self._match_iter(a, iter([b]), p))

    def _match_from(self, result: FlowResult, p: torch.Tensor) -> MatchResult:
        """:meth:`match`'s sparse path on a :meth:`predict` result of the same pair (no network run).

        Samples the result's coarse flow as :meth:`match` does, and its dense confidence at each point's
        pixel (which :meth:`match` computes from the same cues), so one :meth:`predict` gives both the
        dense flow and the matches (equal to float rounding).
        """
        if result.coarse_flow is None or not self.matches_from_coarse_flow:
            return super()._match_from(result, p)  # the dense flow, border-clamped as the sparse path
        h, w = result.flow.shape[-2:]
        size = tuple(result.working_size) if result.working_size is not None else (h, w)
        dev = result.coarse_flow.device
        q = full_to_low_coords(self._points_to_work(p, (h, w), size).to(dev), STRIDE)[None]  # [1, N, 2] grid coords
        f = sample(result.coarse_flow[:1].float(), q, mode="bilinear", padding="border")[0]  # [N, 2] input pixels
        conf, visible = sample_judgement(result, p)
        return MatchResult(points=(p.to(dev) + f).cpu(), confidence=conf, visible=visible)

    @torch.no_grad()
    def match_frames(self, query: ImageLike, frames: Iterable[ImageLike], points) -> Iterator[MatchResult]:
        """Match query points of one frame against many frames, reusing the query frame's work.

        The query image's CNN features and semantic tokens are computed once; target frames run
        in batches of ``frame_batch``. Yields one :class:`MatchResult` per frame, in order.
        """
        if self._beyond_network:  # the dense flow's matches (the generic path)
            yield from super().match_frames(query, frames, points)
            return
        q = single_pair(to_batch(query), "match_frames")
        p = points_tensor(points, q.shape[-2:])
        yield from self._match_iter(q, (single_pair(to_batch(f), "match_frames") for f in frames), p)

    @torch.no_grad()
    def match_frames_with_backward(self, query: ImageLike, frames: Iterable[ImageLike],
                                   points) -> Iterator[tuple[MatchResult, MatchResult]]:
        """:meth:`match_frames` plus the backward check, one network pass per (query, frame) pair.

        Yields ``(forward, backward)`` per frame: ``forward`` as :meth:`match_frames`; ``backward``
        the matches of the forward predictions back into the query frame, equal (to float rounding)
        to ``match(frame, query, forward.points)``. Each frame is encoded once and both directions
        come from one transformer pass (it is symmetric in its two inputs), where the separate
        backward :meth:`match` would encode both images again and rerun the transformer.
        """
        if self._beyond_network:  # the dense flow's matches (the generic path)
            yield from super().match_frames_with_backward(query, frames, points)
            return
        q = single_pair(to_batch(query), "match_frames_with_backward")
        p = points_tensor(points, q.shape[-2:])
        yield from self._match_iter(q, (single_pair(to_batch(f), "match_frames_with_backward") for f in frames), p,
                                    backward=True)

    @property
    def matches_from_coarse_flow(self) -> bool:
        """The sparse path samples the 1/8 flow, unless a learned upsampler or a refinement stage makes the
        dense flow differ from it (then it needs the dense flow)."""
        return self.net.upsampler is None and not self._beyond_network

    @property
    def _beyond_network(self) -> bool:
        """The returned flow is more than the network's (a refinement stage, test-time rotations): the sparse
        paths then sample the dense flow (the generic paths) instead of the network's grid."""
        return self.refiner is not None or self.test_rotations > 1

    def _match_iter(self, q01: torch.Tensor, frames: Iterator[torch.Tensor], p: torch.Tensor, backward: bool = False) -> Iterator:
        """Matches of ``p`` [N, 2] of query ``q01`` [1, 3, H, W] in each frame: one pass per frame for both
        directions (the backward flow is a cue of the confidence); with ``backward``, ``(forward, backward)``."""
        h, w = q01.shape[-2:]
        up = self.net.upsampler is not None  # a learned upsampler: sample the full flow
        size = self.plan(h, w)
        qs = self._encode(self._resize(q01, size).to(self.device))
        pw = self._points_to_work(p, (h, w), size).to(self.device)
        scale = torch.tensor([w / size[1], h / size[0]], device=self.device)
        p_dev, q_grey = p.to(self.device), normalised_grey(q01.to(self.device))
        cal = self.confidence_calibration
        pending: list[torch.Tensor] = []

        def to_work(x: torch.Tensor) -> torch.Tensor:  # input-pixel points [n, N, 2] -> working pixels
            return self._points_to_work(x, (h, w), size)

        def judged(points: torch.Tensor, cues: dict) -> MatchResult:
            return MatchResult(points=points.cpu(), confidence=cal.confidence(cues).clamp(0, 1).cpu(),
                               visible=cal.visible(cues).cpu())

        def cues_at(src: Grey, dst: Grey, there: NetOutput, back: NetOutput, pts: torch.Tensor) -> dict:
            """Cues at the pixels nearest ``pts`` [n, N, 2] (a point's confidence is its pixel's, as the dense one)."""
            px = nearest_pixel(pts, (h, w))
            f, peak = self._sparse(there, to_work(px))
            f = f * scale
            b = self._sparse(back, to_work(px + f))[0] * scale
            return point_cues(src, dst, px, f, f + b, peak)

        def flush() -> Iterator:
            frames_in = torch.cat(pending, 0).to(self.device)  # [n, 3, H, W] input size
            pending.clear()
            n = frames_in.shape[0]
            fs = self._encode(self._resize(frames_in, size))
            with self._autocast():
                out, back = self.net.match_states(qs.expand(n), fs, upsample=up, bidirectional=True)
            p_n = p_dev[None].expand(n, -1, -1)
            pred = p_n + self._sparse(out, pw[None].expand(n, -1, -1))[0] * scale  # [n, N, 2] input pixels of the frames
            query, grey = Grey(*(t.expand(n, -1, -1, -1) for t in q_grey)), normalised_grey(frames_in)
            there = cues_at(query, grey, out, back, p_n)  # each [n, N]
            if backward:
                returned = pred + self._sparse(back, to_work(pred))[0] * scale  # [n, N, 2] input pixels of the query frame
                home = cues_at(grey, query, back, out, pred)
            for i in range(n):
                fwd = judged(pred[i], {k: v[i] for k, v in there.items()})
                yield (fwd, judged(returned[i], {k: v[i] for k, v in home.items()})) if backward else fwd

        for frame in frames:
            pending.append(check_frame_size(frame, (h, w)))
            if len(pending) >= self.frame_batch:
                yield from flush()
        if pending:
            yield from flush()


def _square(pixels: int) -> str:
    side = 16 * -(-int(pixels ** 0.5) // 16)
    return f"{side}x{side}"

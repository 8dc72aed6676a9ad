"""Point tracking through a video file by direct query-frame-to-frame matching (the paper's protocol).

Frames are streamed with OpenCV one at a time (a long video is never held in memory); every frame
is matched directly against the query frame, and a point is visible when the forward-backward round
trip returns within a threshold (see :mod:`doduo.track.protocol`). Coordinates are doduo pixels of
the video frames: (x, y), pixel centres at integers.
"""
from __future__ import annotations

import contextlib
import csv
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator, Optional, Union

import numpy as np
import torch
from tqdm.auto import tqdm

from ..interface import CorrespondenceModel
from ..sizing import GrowingSide
from ..lookahead import Remembered
from .protocol import FB_THRESHOLD, check_rule, match_with_backward, predict_occlusion
from .video import iter_frames, read_frame, video_info

DEFAULT_MAX_SIDE = 256  # `doduo track`'s working resolution: longer side, as TAP-Vid's 256x256 protocol


@contextlib.contextmanager
def working_side(model: CorrespondenceModel, max_side: Optional[int]):
    """Run ``model`` with its working resolution's longer side bounded by ``max_side`` (None or 0 = as is).

    The model resizes the frames and reports matches in the input's pixels, so tracks stay in video
    pixels. The bound applies to the network (a model with a fixed ``resolution`` keeps it; a tighter
    ``max_side`` of its own wins) and to a refinement stage (``refine_max_side``).
    """
    old, old_refine = model.max_side, model.refine_max_side
    if max_side and model.resolution is None:
        own = None if old is None or isinstance(old, GrowingSide) else int(old)  # a growing bound yields to the tracker's
        model.max_side = int(max_side) if own is None else min(own, int(max_side))
    if max_side and model.refiner is not None:
        model.refine_max_side = int(max_side) if old_refine is None else min(int(old_refine), int(max_side))
    try:
        yield model
    finally:
        model.max_side, model.refine_max_side = old, old_refine


@dataclass
class TrackResult:
    """Tracks of N points through T frames.

    Attributes:
        tracks: ``[N, T, 2]`` float (x, y) in video pixels.
        visible: ``[N, T]`` bool predicted visibility.
        confidence: ``[N, T]`` model confidence (1 for models without one).
        fb_error: ``[N, T]`` forward-backward error in video pixels (NaN when not computed).
        query_frame: index of the query frame.
        fps: frame rate of the video.
    """

    tracks: np.ndarray
    visible: np.ndarray
    confidence: np.ndarray
    fb_error: np.ndarray
    query_frame: int
    fps: float


def track_video(
    model: CorrespondenceModel,
    video: Union[str, os.PathLike],
    query_frame: int,
    points: np.ndarray,
    fb_threshold: Optional[float] = FB_THRESHOLD,
    max_frames: Optional[int] = None,
    progress: bool = True,
    on_frame: Optional[Callable[[int, np.ndarray, np.ndarray, np.ndarray], None]] = None,
    max_side: Optional[int] = None,
    visibility: str = "model",
) -> TrackResult:
    """Track ``points`` of frame ``query_frame`` through the whole video.

    Args:
        model: any :class:`CorrespondenceModel`.
        video: a video file OpenCV can decode.
        query_frame: index of the frame the points are given in.
        points: ``[N, 2]`` (x, y) in pixels of that frame.
        fb_threshold: forward-backward threshold in pixels of a frame scaled to a 256-px longer
            side (so 4.0 means 10 px on a 640-px video); None = no backward pass, all visible
            unless outside the frame.
        max_frames: stop after this many frames.
        progress: show a tqdm bar.
        on_frame: called as ``on_frame(index, frame_rgb, points [N, 2], visible [N])`` for each
            frame in order (e.g. an overlay writer).
        max_side: bound the longer side of the working resolution (see :func:`working_side`;
            None = the model's own policy). Tracks are reported in video pixels either way.
        visibility: the occlusion rule (:data:`doduo.track.protocol.VISIBILITY_RULES`): ``"model"``
            (the model's calibrated visibility call), ``"fb"`` (the round trip against
            ``fb_threshold``, the paper's) or ``"both"``.

    Returns:
        A :class:`TrackResult`.
    """
    check_rule(visibility)
    with working_side(model, max_side):
        return _track_video(model, video, query_frame, points, fb_threshold, max_frames, progress, on_frame, visibility)


def _track_video(model, video, query_frame, points, fb_threshold, max_frames, progress, on_frame, rule) -> TrackResult:
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if max_frames is not None and query_frame >= max_frames:
        raise ValueError(f"query frame {query_frame} is beyond max_frames={max_frames}")
    query = read_frame(video, query_frame)
    h, w = query.shape[:2]
    thr = None if fb_threshold is None else fb_threshold * max(h, w) / 256.0
    info = video_info(video)
    total = min(info["frames"], max_frames) if max_frames else info["frames"]
    bar = tqdm(total=total or None, desc="track", unit="frame", disable=not progress)
    results: dict[int, tuple] = {}
    waiting: dict[int, tuple] = {}  # results whose predecessors are not done yet (keeps on_frame in order)
    order = {"next": 0}

    def deliver(i: int, frame: np.ndarray, p: np.ndarray, c: np.ndarray, e: np.ndarray, v: np.ndarray) -> None:
        results[i] = (p, c, e, v)
        waiting[i] = (frame, p, c, e, v)
        while order["next"] in waiting:
            k = order["next"]
            f, pk, ck, ek, vk = waiting.pop(k)
            if on_frame is not None:
                on_frame(k, f, pk, ~predict_occlusion(pk, ek, ck, (h, w), thr, visible_call=vk, rule=rule))
            bar.update(1)
            order["next"] += 1

    def others() -> Iterator[tuple[int, np.ndarray]]:
        for i, frame in enumerate(iter_frames(video, max_frames)):
            if i == query_frame:
                deliver(i, frame, points, np.ones(len(points)), np.zeros(len(points)), np.ones(len(points), bool))
                continue
            yield i, frame

    seen = Remembered(others())
    frames = (frame for _, frame in seen)
    for m in match_with_backward(model, query, frames, points.astype(np.float32), backward=thr is not None):
        i, frame = seen.pop()
        deliver(i, frame, m.points, m.confidence, m.fb_error, m.visible)
    bar.close()
    idx = sorted(results)
    tr = np.stack([results[i][0] for i in idx], 1)  # [N, T, 2]
    cf = np.stack([results[i][1] for i in idx], 1)  # [N, T]
    fe = np.stack([results[i][2] for i in idx], 1)  # [N, T]
    vc = np.stack([results[i][3] for i in idx], 1)  # [N, T]
    visible = ~predict_occlusion(tr, fe, cf, (h, w), thr, visible_call=vc, rule=rule)
    return TrackResult(tracks=tr, visible=visible, confidence=cf, fb_error=fe, query_frame=query_frame, fps=info["fps"])


@dataclass
class PointTracks:
    """Tracks of N query points through the T frames of an in-memory video (time first, as CoTracker).

    Attributes:
        tracks: ``[T, N, 2]`` float (x, y) in video pixels (pixel centres at integers).
        visible: ``[T, N]`` bool predicted visibility (always True at each point's query frame).
        confidence: ``[T, N]`` model confidence (1 at the query frame and for models without one).
        fb_error: ``[T, N]`` forward-backward error in video pixels (0 at the query frame, NaN when
            the backward pass is off).
        queries: ``[N, 3]`` the queries as given, (t, x, y).
    """

    tracks: np.ndarray
    visible: np.ndarray
    confidence: np.ndarray
    fb_error: np.ndarray
    queries: np.ndarray


def _video_frames(video) -> list:
    """Per-frame views of ``[T, H, W, 3]`` arrays or ``[T, 3, H, W]`` tensors (optionally ``[1, T, ...]``)."""
    if isinstance(video, torch.Tensor):
        v = video.detach().cpu()
        if v.ndim == 5 and v.shape[0] == 1:
            v = v[0]
        if v.ndim != 4 or v.shape[1] != 3:
            raise ValueError(f"a video tensor must be [T, 3, H, W], got {tuple(video.shape)}")
        if v.dtype == torch.uint8:
            v = v.float() / 255.0
        elif not v.is_floating_point():
            raise ValueError(f"a video tensor must be uint8 or float in [0, 1], got {v.dtype}")
        elif v.numel() and (float(v.min()) < -1e-3 or float(v.max()) > 1.0 + 1e-3):
            raise ValueError("a float video tensor must be in [0, 1] (divide a 0..255 video by 255)")
        return [f for f in v.float()]
    v = np.asarray(video)
    if v.ndim == 5 and v.shape[0] == 1:
        v = v[0]
    if v.ndim != 4 or v.shape[-1] != 3:
        raise ValueError(f"a video array must be [T, H, W, 3], got {v.shape}")
    if v.dtype != np.uint8:
        if not np.issubdtype(v.dtype, np.floating) or (v.size and (v.min() < -1e-3 or v.max() > 1.0 + 1e-3)):
            raise ValueError(f"a video array must be uint8 or float in [0, 1], got {v.dtype}")
        v = np.round(np.clip(v, 0.0, 1.0) * 255.0).astype(np.uint8)
    return [np.ascontiguousarray(f) for f in v]


def track_points(
    model: CorrespondenceModel,
    video,
    queries,
    fb_threshold: Optional[float] = FB_THRESHOLD,
    max_side: Optional[int] = None,
    progress: bool = False,
    visibility: str = "model",
) -> PointTracks:
    """Track points of an in-memory video, each from its own query frame (several in one call).

    Every point is matched directly from its query frame into every other frame, before and after
    it (no chaining), with the same forward-backward visibility check as :func:`track_video`.

    Args:
        model: any :class:`CorrespondenceModel`.
        video: uint8 ``[T, H, W, 3]`` array (float arrays in [0, 1] too) or ``[T, 3, H, W]`` tensor,
            float in [0, 1] or uint8; a leading batch dimension of 1 is dropped.
        queries: ``[N, 3]`` rows ``(t, x, y)``: frame index and position in that frame's pixels.
        fb_threshold: forward-backward threshold in pixels of the frame scaled to a 256-px longer
            side; None = no backward pass (points are visible unless outside the frame).
        max_side: bound the working resolution's longer side (see :func:`working_side`).
        progress: show a tqdm bar over frame pairs.
        visibility: the occlusion rule, as :func:`track_video`'s.

    Returns:
        :class:`PointTracks` with ``tracks [T, N, 2]`` and ``visible [T, N]`` (numpy arrays).

    Example::

        video = np.stack(frames)                       # [T, H, W, 3] uint8
        q = np.array([[0, 120.0, 80.0], [10, 40.0, 33.0]])   # (t, x, y)
        res = track_points(doduo.load(), video, q)
        res.tracks.shape, res.visible.shape            # (T, 2, 2), (T, 2)
    """
    frames = _video_frames(video)
    t_total = len(frames)
    if t_total == 0:
        raise ValueError("the video has no frames")
    q = np.asarray(queries, dtype=np.float64)
    if q.ndim == 3 and q.shape[0] == 1:
        q = q[0]
    if q.ndim != 2 or q.shape[1] != 3:
        raise ValueError(f"queries must be [N, 3] rows (t, x, y), got shape {q.shape}")
    if not np.isfinite(q).all():
        raise ValueError("queries contain NaN or infinite values")
    qt = np.round(q[:, 0]).astype(np.int64)
    if np.any(np.abs(q[:, 0] - qt) > 1e-6) or np.any((qt < 0) | (qt >= t_total)):
        raise ValueError(f"query times must be frame indices in [0, {t_total}), got {q[:, 0].tolist()}")
    n = len(q)
    first = frames[0]
    h, w = (first.shape[-2:] if isinstance(first, torch.Tensor) else first.shape[:2])
    thr = None if fb_threshold is None else fb_threshold * max(h, w) / 256.0
    tracks = np.repeat(q[None, :, 1:], t_total, axis=0)  # [T, N, 2]
    conf = np.ones((t_total, n))
    fb = np.full((t_total, n), np.nan)
    call = np.ones((t_total, n), bool)
    check_rule(visibility)
    pairs = len(np.unique(qt)) * (t_total - 1) if n else 0
    bar = tqdm(total=pairs, desc="track", unit="pair", disable=not progress)
    with working_side(model, max_side):
        for t in np.unique(qt):
            idx = np.nonzero(qt == t)[0]
            fb[t, idx] = 0.0
            others = [s for s in range(t_total) if s != t]
            pts = q[idx, 1:].astype(np.float32)
            matches = match_with_backward(model, frames[t], (frames[s] for s in others), pts, backward=thr is not None)
            for s, m in zip(others, matches):
                tracks[s, idx], conf[s, idx], fb[s, idx], call[s, idx] = m.points, m.confidence, m.fb_error, m.visible
                bar.update(1)
    bar.close()
    visible = ~predict_occlusion(tracks, fb, conf, (h, w), thr, visible_call=call, rule=visibility)
    visible[qt, np.arange(n)] = True
    return PointTracks(tracks=tracks, visible=visible, confidence=conf, fb_error=fb, queries=q)


def output_paths(out: Union[str, os.PathLike], *suffixes: str) -> tuple[Path, ...]:
    """``OUT`` + each suffix; a trailing ``.npz`` / ``.csv`` of ``out`` is dropped, any other dot is kept.

    So ``-o o/cam.1`` and ``-o o/cam.2`` give ``o/cam.1.npz`` and ``o/cam.2.npz``, not the same file.
    """
    out = Path(out)
    base = out.with_suffix("") if out.suffix in (".npz", ".csv") else out
    return tuple(base.with_name(base.name + s) for s in suffixes)


def save_tracks(result: TrackResult, out: Union[str, os.PathLike]) -> tuple[Path, Path]:
    """Write ``OUT.npz`` (tracks, visible, confidence, fb_error, query_frame) and ``OUT.csv``.

    The CSV has one row per (point, frame): ``point,frame,x,y,visible,confidence``.
    """
    npz, csv_path = output_paths(out, ".npz", ".csv")
    npz.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(npz, tracks=result.tracks.astype(np.float32), visible=result.visible, confidence=result.confidence.astype(np.float32),
                        fb_error=result.fb_error.astype(np.float32), query_frame=result.query_frame, fps=result.fps)
    with open(csv_path, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["point", "frame", "x", "y", "visible", "confidence"])
        n, t = result.visible.shape
        for i in range(n):
            for k in range(t):
                x, y = result.tracks[i, k]
                wr.writerow([i, k, f"{x:.2f}", f"{y:.2f}", int(result.visible[i, k]), f"{result.confidence[i, k]:.3f}"])
    return npz, csv_path

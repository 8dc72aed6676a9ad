"""The paper's TAP-Vid protocol on one prepared video, scored with oracle and honest occlusion.

For each query frame, every frame to be scored ('first': the later frames; 'strided': all others)
is matched directly against the query frame and the prediction is the match of the query point.

* **Oracle AJ** (what the authors' default scoring reported): predicted occlusion := ground truth.
* **Honest AJ**: occlusion predicted by the model with a forward-backward check (and optionally a
  confidence threshold), see :func:`doduo.track.protocol.predict_occlusion`; ``aj_honest_model``
  and ``oa_honest_model`` score the model's own visibility call instead (:mod:`doduo.confidence`).

δ_avg (``average_pts_within_thresh``) and AD do not depend on the occlusion prediction.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
from tqdm.auto import tqdm

from ..interface import CorrespondenceModel
from ..track.protocol import FB_THRESHOLD, match_with_backward, predict_occlusion
from .metrics import THRESHOLDS, average_distance, compute_tapvid_metrics
from .tapvid import TapVidVideo, pixel_to_raster, raster_to_pixel

FB_SWEEP = (2.0, 4.0, 8.0, 16.0)
DEFAULT_GAP_BUCKETS = ((1, 5), (6, 15), (16, 10**9))


@dataclass
class ProtocolConfig:
    """Settings of the protocol (stored with results so a resumed run can check them).

    Attributes:
        query_mode: ``'first'`` or ``'strided'``.
        fb_threshold: forward-backward threshold in evaluation-raster pixels (None = no check).
        conf_threshold: confidence threshold (None = not used).
        visibility: the occlusion rule of ``aj_honest`` (:data:`doduo.track.protocol.VISIBILITY_RULES`;
            ``"fb"``, the paper's, by default).
        backward: run the backward matches (needed for ``fb_threshold``).
        gap_buckets: inclusive frame-gap ranges for the long-range breakdown.
    """

    query_mode: str = "first"
    fb_threshold: Optional[float] = FB_THRESHOLD
    conf_threshold: Optional[float] = None
    visibility: str = "fb"
    backward: bool = True
    gap_buckets: Sequence[Sequence[int]] = field(default_factory=lambda: DEFAULT_GAP_BUCKETS)


@dataclass
class VideoPrediction:
    """Predictions for every query of one video, in raster pixels.

    Attributes:
        tracks: ``[N, T, 2]`` (x, y) predicted positions (the query point itself at its own frame,
            unscored frames hold the query point too).
        confidence: ``[N, T]`` model confidence (1 where not computed).
        fb_error: ``[N, T]`` round-trip error in raster pixels (NaN where not computed).
        visible_call: ``[N, T]`` bool, the model's visibility call (True where not computed).
    """

    tracks: np.ndarray
    confidence: np.ndarray
    fb_error: np.ndarray
    visible_call: np.ndarray


def frames_to_score(query_frame: int, num_frames: int, query_mode: str) -> list[int]:
    """Frames matched against ``query_frame``: later ones ('first') or all others ('strided')."""
    if query_mode == "first":
        return list(range(query_frame + 1, num_frames))
    if query_mode == "strided":
        return [t for t in range(num_frames) if t != query_frame]
    raise ValueError(f"unknown query_mode {query_mode!r}; use 'first' or 'strided'")


def predict_video(model: CorrespondenceModel, video: TapVidVideo, config: ProtocolConfig, progress: bool = False) -> VideoPrediction:
    """Run the protocol on one video (see the module docstring)."""
    n, t_total = video.target_points.shape[:2]
    qt = np.round(video.query_points[:, 0]).astype(int)  # [N]
    q_xy = video.query_points[:, [2, 1]]  # [N, 2] raster (x, y)
    tracks = np.repeat(q_xy[:, None], t_total, axis=1).astype(np.float64)  # [N, T, 2]
    conf = np.ones((n, t_total))
    fb = np.full((n, t_total), np.nan)
    call = np.ones((n, t_total), bool)
    pairs = sum(len(frames_to_score(t, t_total, config.query_mode)) for t in np.unique(qt))
    bar = tqdm(total=pairs, desc=f"{video.name}", unit="pair", leave=False, disable=not progress)
    for t in np.unique(qt):
        idx = np.nonzero(qt == t)[0]
        targets = frames_to_score(int(t), t_total, config.query_mode)
        pts = raster_to_pixel(q_xy[idx]).astype(np.float32)  # [n_t, 2] doduo pixels
        frames = (video.video[s] for s in targets)
        for s, m in zip(targets, match_with_backward(model, video.video[t], frames, pts, backward=config.backward)):
            tracks[idx, s] = pixel_to_raster(m.points)
            conf[idx, s] = m.confidence
            fb[idx, s] = m.fb_error
            call[idx, s] = m.visible
            bar.update(1)
    bar.close()
    return VideoPrediction(tracks=tracks, confidence=conf, fb_error=fb, visible_call=call)


def honest_occlusion(video: TapVidVideo, pred: VideoPrediction, fb_threshold: Optional[float], conf_threshold: Optional[float],
                     rule: str = "fb") -> np.ndarray:
    """``[N, T]`` predicted occlusion by ``rule``; the query frame itself is always visible."""
    occ = predict_occlusion(raster_to_pixel(pred.tracks), pred.fb_error, pred.confidence, video.video.shape[1:3], fb_threshold,
                            conf_threshold, visible_call=pred.visible_call, rule=rule)
    qt = np.round(video.query_points[:, 0]).astype(int)
    occ[np.arange(len(qt)), qt] = False
    return occ


def _restrict(mask_out: np.ndarray, gt_occ: np.ndarray, pred_occ: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    # entries marked occluded in both GT and prediction add nothing to jaccard or pts_within
    return gt_occ | mask_out, pred_occ | mask_out


def score_video(video: TapVidVideo, pred: VideoPrediction, config: ProtocolConfig) -> dict:
    """All scores of one video as plain floats (JSON-ready).

    Keys: ``aj_oracle``, ``aj_honest``, ``delta_avg``, ``oa_honest``, ``ad``, ``jaccard_{k}_oracle``,
    ``jaccard_{k}_honest``, ``pts_within_{k}``, ``aj_honest_fb{thr}`` (threshold sweep),
    ``delta_avg_gap{a}-{b}`` / ``aj_oracle_gap{a}-{b}`` (long-range breakdown), ``n_queries``, ``n_frames``.
    """
    args = (video.query_points[None], video.occluded[None], video.target_points[None])
    mode = config.query_mode
    oracle = compute_tapvid_metrics(*args, video.occluded[None], pred.tracks[None], mode)
    pred_occ = honest_occlusion(video, pred, config.fb_threshold, config.conf_threshold, config.visibility)
    honest = compute_tapvid_metrics(*args, pred_occ[None], pred.tracks[None], mode)
    by_model = compute_tapvid_metrics(*args, honest_occlusion(video, pred, None, None, "model")[None], pred.tracks[None], mode)
    out = {
        "aj_oracle": float(oracle["average_jaccard"][0]),
        "aj_honest": float(honest["average_jaccard"][0]),
        "delta_avg": float(oracle["average_pts_within_thresh"][0]),
        "oa_honest": float(honest["occlusion_accuracy"][0]),
        "ad": float(average_distance(*args, pred.tracks[None], mode)[0]),
        "aj_honest_model": float(by_model["average_jaccard"][0]),
        "oa_honest_model": float(by_model["occlusion_accuracy"][0]),
    }
    for k in THRESHOLDS:
        out[f"pts_within_{k}"] = float(oracle[f"pts_within_{k}"][0])
        out[f"jaccard_{k}_oracle"] = float(oracle[f"jaccard_{k}"][0])
        out[f"jaccard_{k}_honest"] = float(honest[f"jaccard_{k}"][0])
    if config.backward:
        for thr in FB_SWEEP:
            occ = honest_occlusion(video, pred, thr, config.conf_threshold, "fb")
            out[f"aj_honest_fb{thr:g}"] = float(compute_tapvid_metrics(*args, occ[None], pred.tracks[None], mode)["average_jaccard"][0])
    qt = np.round(video.query_points[:, 0]).astype(int)
    gap = np.abs(np.arange(video.occluded.shape[1])[None] - qt[:, None])  # [N, T]
    for lo, hi in config.gap_buckets:
        outside = (gap < lo) | (gap > hi)
        if not (~outside & ~video.occluded).any():
            continue
        g_occ, p_occ = _restrict(outside, video.occluded, video.occluded)
        m = compute_tapvid_metrics(video.query_points[None], g_occ[None], video.target_points[None], p_occ[None], pred.tracks[None], mode)
        tag = f"{lo}-{hi}" if hi < 10**9 else f"{lo}+"
        out[f"delta_avg_gap{tag}"] = float(m["average_pts_within_thresh"][0])
        out[f"aj_oracle_gap{tag}"] = float(m["average_jaccard"][0])
    out["n_queries"] = int(video.query_points.shape[0])
    out["n_frames"] = int(video.occluded.shape[1])
    return out


def prediction_arrays(video: TapVidVideo, pred: VideoPrediction, config: ProtocolConfig) -> dict[str, np.ndarray]:
    """One video's predictions in the TAP-Vid layout, ready for ``np.savez`` and for re-scoring.

    Keys: ``query_points`` ``[N, 3]`` (t, y, x), ``tracks`` ``[N, T, 2]`` (x, y), both in pixels of
    the evaluation raster (pixel i covers [i, i + 1), as ``compute_tapvid_metrics`` expects);
    ``occluded`` / ``visible`` ``[N, T]`` bool, the model's own (honest) occlusion with the run's
    thresholds; ``confidence`` and ``fb_error`` ``[N, T]`` (raw, to re-threshold). Frames the query
    mode does not score (before the query frame in 'first' mode) hold the query point.
    """
    occ = honest_occlusion(video, pred, config.fb_threshold, config.conf_threshold, config.visibility)
    return {"query_points": video.query_points.astype(np.float64), "tracks": pred.tracks.astype(np.float64),  # exact re-scoring
            "occluded": occ, "visible": ~occ, "confidence": pred.confidence.astype(np.float32),
            "fb_error": pred.fb_error.astype(np.float32), "visible_call": pred.visible_call}


def evaluate_video(model: CorrespondenceModel, video: TapVidVideo, config: ProtocolConfig, progress: bool = False,
                   record: Optional[dict] = None) -> dict:
    """:func:`predict_video` then :func:`score_video`, with the wall time in ``seconds``.

    ``record``, when given, is filled with :func:`prediction_arrays` (the predictions themselves).
    """
    start = time.perf_counter()
    pred = predict_video(model, video, config, progress=progress)
    scores = score_video(video, pred, config)
    scores["seconds"] = round(time.perf_counter() - start, 3)
    if record is not None:
        record.update(prediction_arrays(video, pred, config))
    return scores

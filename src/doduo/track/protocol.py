"""Direct query-frame-to-frame matching, the paper's tracking protocol (shared by TAP-Vid and tracking).

Every frame is matched directly against the query frame (no chaining), the prediction being the
match of the query point (the models' sparse path). Occlusion is predicted honestly, by one of the
:data:`VISIBILITY_RULES`: ``"fb"``, the paper's forward-backward check (the predicted point is
matched back into the query frame and called occluded when the round trip misses the query by
more than a threshold); ``"model"``, the model's own visibility call (:mod:`doduo.confidence`,
calibrated, with the round trip among its cues); ``"both"``, occluded when either says so. A point
that leaves the frame is occluded under every rule, and (optionally) one whose confidence is below
a threshold.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Iterable, Iterator, Optional, Sequence

import numpy as np

from ..conventions import outside_image
from ..interface import CorrespondenceModel

# forward-backward check: a point is occluded when its round trip misses by more than this many pixels
# of a 256-px raster (TAP-Vid's evaluation raster; `doduo track` scales it with the video's longer side)
FB_THRESHOLD = 4.0
VISIBILITY_RULES = ("model", "fb", "both")


@dataclass
class FrameMatches:
    """Matches of N query points in one frame (doduo pixel coordinates of that frame).

    Attributes:
        points: ``[N, 2]`` float (x, y) predicted positions.
        confidence: ``[N]`` model confidence in [0, 1] (1 for models without one).
        fb_error: ``[N]`` round-trip error in pixels (NaN when the backward pass is off).
        visible: ``[N]`` bool, the model's visibility call.
    """

    points: np.ndarray
    confidence: np.ndarray
    fb_error: np.ndarray
    visible: np.ndarray


def match_with_backward(
    model: CorrespondenceModel, query_image, frames: Iterable, points: np.ndarray, backward: bool = True
) -> Iterator[FrameMatches]:
    """Forward matches of ``points`` [N, 2] into every frame, with the forward-backward error.

    Args:
        model: any :class:`CorrespondenceModel`.
        query_image: the query frame (any :mod:`doduo.io` image).
        frames: iterable of frames of the same size (consumed lazily, one at a time).
        points: ``[N, 2]`` (x, y) query points in doduo pixel coordinates.
        backward: also match each prediction back into the query frame
            (:meth:`CorrespondenceModel.match_frames_with_backward`: one pass per pair for Doduo,
            a second ``match`` per frame by default).

    Yields:
        One :class:`FrameMatches` per frame.
    """
    points = np.asarray(points, dtype=np.float32).reshape(-1, 2)
    if backward and points.shape[0]:
        for res, back in model.match_frames_with_backward(query_image, frames, points):
            err = np.linalg.norm(back.points.detach().cpu().numpy() - points, axis=-1)
            yield _frame_matches(res, err)
        return
    for res in model.match_frames(query_image, frames, points):
        yield _frame_matches(res, np.full(points.shape[0], np.nan))


def _frame_matches(res, fb_error: np.ndarray) -> FrameMatches:
    """A :class:`~doduo.results.MatchResult` as numpy :class:`FrameMatches`."""
    return FrameMatches(points=res.points.detach().cpu().numpy().astype(np.float64),
                        confidence=res.confidence.detach().cpu().numpy().astype(np.float64), fb_error=fb_error,
                        visible=res.visible.detach().cpu().numpy().astype(bool))


def check_rule(rule: str) -> str:
    """``rule`` unchanged when it is one of :data:`VISIBILITY_RULES`, else a ValueError."""
    if rule not in VISIBILITY_RULES:
        raise ValueError(f"unknown visibility rule {rule!r}; use one of {', '.join(VISIBILITY_RULES)}")
    return rule


def predict_occlusion(
    points: np.ndarray,
    fb_error: np.ndarray,
    confidence: np.ndarray,
    size: Sequence[int],
    fb_threshold: Optional[float],
    conf_threshold: Optional[float] = None,
    visible_call: Optional[np.ndarray] = None,
    rule: str = "fb",
) -> np.ndarray:
    """Honest occlusion flags by one of the :data:`VISIBILITY_RULES` (and optionally the confidence).

    Args:
        points: ``[..., 2]`` predicted (x, y) in doduo pixels of a frame of ``size = (H, W)``.
        fb_error: ``[...]`` round-trip error in the same pixels (NaN = not computed, never occludes).
        confidence: ``[...]`` confidence in [0, 1].
        fb_threshold: occluded when ``fb_error > fb_threshold``; None disables the test.
        conf_threshold: occluded when ``confidence < conf_threshold``; None disables the test.
        visible_call: ``[...]`` bool, the model's visibility call (needed by the rules "model" and "both").
        rule: ``"fb"`` (the round trip), ``"model"`` (the model's call) or ``"both"`` (either).

    Returns:
        ``[...]`` bool, True = predicted occluded. Points outside the frame are always occluded.
    """
    check_rule(rule)
    occ = outside_image(points, size)
    if rule in ("fb", "both") and fb_threshold is not None:
        occ |= np.nan_to_num(fb_error, nan=0.0) > fb_threshold
    if rule in ("model", "both"):
        if visible_call is None:
            raise ValueError(f"the visibility rule {rule!r} needs the model's visibility call")
        occ |= ~np.asarray(visible_call, bool)
    if conf_threshold is not None:
        occ |= confidence < conf_threshold
    return occ

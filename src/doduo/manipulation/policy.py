"""Goal-conditioned pick-and-place driven by dense correspondence (paper §IV-D).

Each call of :meth:`CorrespondencePolicy.act`:

1. predicts the dense flow from the current RGB image to the goal RGB image with any
   :class:`doduo.interface.CorrespondenceModel` (``doduo.load(name)``), with a per-pixel confidence: the
   model's own (e.g. Doduo's matching probability) or, for models without one (optical flow),
   forward-backward consistency ``exp(-(|f(p) + b(p + f(p))| / cycle_tol)^2)``;
2. selects one object pixel by its displacement (:mod:`doduo.manipulation.selection`);
3. back-projects it with the current depth, and its match with the goal depth (or, without a goal
   depth, at the picked point's depth), into camera-frame 3D points;
4. returns the pick-and-place, flagged ``done`` when the selected displacement is below
   ``stop_px`` (the object already looks like the goal).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional, Sequence

import numpy as np
import torch

from ..interface import CorrespondenceModel
from ..conventions import round_trip_error
from .geometry import depth_at, lift
from .selection import SelectionConfig, select_point

CONFIDENCE_SOURCES = ("auto", "model", "cycle", "none")


@dataclass(frozen=True)
class PolicyConfig:
    """Policy settings.

    Attributes:
        selection: the point-selection rule.
        confidence: "auto" or "model" (the model's calibrated per-pixel confidence, :mod:`doduo.confidence`),
            "cycle" (a Gaussian of the forward-backward error, scale ``cycle_tol``) or "none".
        cycle_tol: pixel scale of the forward-backward confidence.
        stop_px: stop when the selected displacement is below this many pixels.
        depth_window: search radius (pixels) for a valid depth around a chosen pixel.
    """

    selection: SelectionConfig = field(default_factory=SelectionConfig)
    confidence: str = "auto"
    cycle_tol: float = 3.0
    stop_px: float = 3.0
    depth_window: int = 3

    def __post_init__(self) -> None:
        if self.confidence not in CONFIDENCE_SOURCES:
            raise ValueError(f"confidence must be one of {', '.join(CONFIDENCE_SOURCES)}, got {self.confidence!r}")


@dataclass
class Action:
    """A pick-and-place in the camera frame (metres) with the pixels it came from.

    Attributes:
        pick_xyz, place_xyz: ``[3]`` camera-frame points (NaN when ``valid`` is False).
        pick_px, place_px: ``[2]`` (x, y) pixels in the current and goal images.
        displacement_px: flow magnitude at ``pick_px``.
        confidence: match confidence at ``pick_px``.
        done: the stopping criterion fired (nothing left to correct).
        valid: a pick-and-place could be formed (some pixel was eligible and had depth).
        n_candidates: eligible pixels.
    """

    pick_xyz: np.ndarray
    place_xyz: np.ndarray
    pick_px: np.ndarray
    place_px: np.ndarray
    displacement_px: float
    confidence: float
    done: bool
    valid: bool = True
    n_candidates: int = 0


def _nan_action(done: bool) -> Action:
    nan3, nan2 = np.full(3, np.nan), np.full(2, np.nan)
    return Action(nan3, nan3.copy(), nan2, nan2.copy(), float("nan"), 0.0, done=done, valid=False)


class CorrespondencePolicy:
    """Zero-shot goal-conditioned manipulation policy around a correspondence model.

    Args:
        model: any :class:`doduo.interface.CorrespondenceModel`.
        config: :class:`PolicyConfig`.
        seed: seed of the generator used by the ``"random"`` selection rule.

    Example:
        >>> policy = CorrespondencePolicy(doduo.load("dinov2-softargmax"))
        >>> a = policy.act(rgb, depth, goal_rgb, (fx, fy, cx, cy), object_mask=mask)
        >>> a.pick_xyz, a.place_xyz, a.done
    """

    def __init__(self, model: CorrespondenceModel, config: PolicyConfig = PolicyConfig(), seed: int = 0):
        self.model, self.config = model, config
        self.rng = np.random.default_rng(seed)

    @torch.no_grad()
    def correspondence(self, current_rgb, goal_rgb) -> tuple[np.ndarray, Optional[np.ndarray]]:
        """Flow ``[H, W, 2]`` (x, y) current -> goal and confidence ``[H, W]`` in [0, 1] (or None)."""
        source = self.config.confidence
        res = self.model.predict(current_rgb, goal_rgb, with_confidence=source in ("auto", "model"))
        flow = res.flow[:1].float()  # [1, 2, H, W]
        conf = None
        if source in ("auto", "model"):
            conf = res.confidence[0].float().clamp(0, 1).cpu().numpy()  # [H, W]
        elif source == "cycle":
            back = self.model.flow(goal_rgb, current_rgb)[:1].float()  # [1, 2, H, W]
            err = round_trip_error(flow, back)[0]  # [H, W]
            conf = torch.exp(-(err / self.config.cycle_tol) ** 2).cpu().numpy()
        return flow[0].permute(1, 2, 0).cpu().numpy(), conf

    def act(self, current_rgb, current_depth: np.ndarray, goal_rgb, intrinsics: Sequence[float],
            object_mask: Optional[np.ndarray] = None, goal_depth: Optional[np.ndarray] = None,
            goal_mask: Optional[np.ndarray] = None) -> Action:
        """One pick-and-place towards the goal.

        Args:
            current_rgb: current image ``[H, W, 3]`` (any form :mod:`doduo.io` accepts).
            current_depth: ``[H, W]`` z-depth in metres of the current view, 0 = missing.
            goal_rgb: goal image, same size.
            intrinsics: ``(fx, fy, cx, cy)``.
            object_mask: ``[H, W]`` bool, where the object is in the current view (None = every
                pixel with depth).
            goal_depth: optional ``[H, W]`` goal depth, used to place at the goal's surface height.
            goal_mask: optional ``[H, W]`` bool object mask in the goal view; matches landing off it
                are ignored.

        Returns:
            An :class:`Action` in the camera frame.
        """
        flow, conf = self.correspondence(current_rgb, goal_rgb)
        return self.act_from_flow(flow, conf, current_depth, intrinsics, object_mask, goal_depth, goal_mask)

    def act_from_flow(self, flow: np.ndarray, confidence: Optional[np.ndarray], current_depth: np.ndarray,
                      intrinsics: Sequence[float], object_mask: Optional[np.ndarray] = None,
                      goal_depth: Optional[np.ndarray] = None, goal_mask: Optional[np.ndarray] = None) -> Action:
        """Steps 2-4 of :meth:`act` for a given flow ``[H, W, 2]`` and confidence ``[H, W]`` (or None)."""
        depth = np.asarray(current_depth, np.float64)
        if depth.shape != flow.shape[:2]:
            raise ValueError(f"depth {depth.shape} and flow {flow.shape[:2]} must have the same size")
        valid = np.isfinite(depth) & (depth > 0)
        mask = valid if object_mask is None else np.asarray(object_mask, bool)
        if mask.shape != depth.shape:
            raise ValueError(f"object_mask must be [H, W] = {depth.shape}, got {mask.shape}")
        sel = select_point(flow, confidence, mask, valid, goal_mask, self.config.selection, self.rng)
        if sel is None:
            return _nan_action(done=False)
        done = sel.displacement < self.config.stop_px
        z_pick = depth_at(depth, sel.pick_px, self.config.depth_window, mask & valid)
        z_place = float("nan")
        if goal_depth is not None:
            z_place = depth_at(goal_depth, sel.place_px, self.config.depth_window, goal_mask)
        if not np.isfinite(z_place):
            z_place = z_pick
        if not np.isfinite(z_pick):
            return _nan_action(done=done)
        return Action(pick_xyz=lift(sel.pick_px, z_pick, intrinsics), place_xyz=lift(sel.place_px, z_place, intrinsics),
                      pick_px=sel.pick_px, place_px=sel.place_px, displacement_px=sel.displacement,
                      confidence=sel.confidence, done=done, valid=True, n_candidates=sel.n_candidates)

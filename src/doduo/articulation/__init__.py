"""Articulation estimation from RGB-D correspondences (paper Sec. IV-C).

>>> import doduo
>>> from doduo.articulation import articulation_from_rgbd
>>> res = articulation_from_rgbd(doduo.load("dis"), rgb0, depth0, rgb1, depth1, (fx, fy, cx, cy))  # doctest: +SKIP
>>> res.joint.type, res.joint.axis, res.joint.pivot, res.joint.state  # doctest: +SKIP

Conventions: points in the source camera frame (x right, y down, z forward, metres); depth is
z-depth in metres with 0 = invalid; joint conventions in :mod:`doduo.articulation.joints`; metrics
in :mod:`doduo.articulation.errors`. Method and benchmark: docs/articulation.md.
"""
from .estimate import ArticulationResult, articulation_from_flow, articulation_from_rgbd, estimate_articulation, split_moving_part
from .joints import DegenerateMotionError, Joint, fit_joint, fit_prismatic, fit_revolute, fit_static
from .lifting import LiftedPairs, flow_targets, grid_pixels, lift_correspondences, lookup_depth
from .errors import axis_angle_error, axis_position_error, correspondence_distance, joint_errors, state_error
from .rigid import DEFAULT_THRESHOLD, RigidFit, fit_rigid, ransac_rigid

__all__ = [
    "ArticulationResult", "articulation_from_flow", "articulation_from_rgbd", "estimate_articulation", "split_moving_part",
    "DegenerateMotionError", "Joint", "fit_joint", "fit_prismatic", "fit_revolute", "fit_static",
    "LiftedPairs", "flow_targets", "grid_pixels", "lift_correspondences", "lookup_depth",
    "axis_angle_error", "axis_position_error", "correspondence_distance", "joint_errors", "state_error",
    "DEFAULT_THRESHOLD", "RigidFit", "fit_rigid", "ransac_rigid",
]

"""Zero-shot goal-conditioned manipulation driven by dense correspondence, and a simulated benchmark.

Library: :class:`CorrespondencePolicy` turns any correspondence model into a pick-and-place
policy (:mod:`doduo.manipulation.policy`, point selection in :mod:`doduo.manipulation.selection`).
Benchmark: tabletop scenes in MuJoCo (a flex cloth, a volumetric flex plush toy, a rigid peg and
slot with contact; :mod:`doduo.manipulation.tasks`, :mod:`doduo.manipulation.peg`), a mocap gripper
(:mod:`doduo.manipulation.grasp`), rendered by :class:`doduo.sim.Renderer`, run by
:func:`doduo.manipulation.bench.run_benchmark`. See docs/manipulation.md.

>>> import doduo
>>> from doduo.manipulation import CorrespondencePolicy
>>> policy = CorrespondencePolicy(doduo.load("dinov2-softargmax"))
>>> action = policy.act(rgb, depth, goal_rgb, intrinsics, object_mask=mask)  # doctest: +SKIP
"""
from .policy import Action, CorrespondencePolicy, PolicyConfig
from .selection import SelectionConfig, select_point

__all__ = ["Action", "CorrespondencePolicy", "PolicyConfig", "SelectionConfig", "select_point"]

"""Back-projection of chosen pixels and the policy's 3D action on a known scene."""
from __future__ import annotations

import numpy as np
import pytest

from fakes import FixedFlowModel

from doduo.manipulation import CorrespondencePolicy, PolicyConfig, SelectionConfig
from doduo.manipulation.geometry import depth_at, lift
from doduo.camera import project

K = (120.0, 110.0, 31.5, 23.5)


def test_lift_inverts_projection():
    rng = np.random.default_rng(0)
    pts = np.stack([rng.uniform(-0.2, 0.2, 20), rng.uniform(-0.2, 0.2, 20), rng.uniform(0.3, 1.5, 20)], 1)
    px = project(pts, K)
    back = np.stack([lift(p, z, K) for p, z in zip(px, pts[:, 2])])
    np.testing.assert_allclose(back, pts, atol=1e-12)


def test_lift_principal_point_is_on_axis():
    np.testing.assert_allclose(lift((K[2], K[3]), 0.7, K), [0.0, 0.0, 0.7])


def test_depth_at_uses_nearest_valid_pixel():
    depth = np.zeros((10, 10))
    depth[5, 7] = 0.9
    depth[5, 2] = 0.5
    assert depth_at(depth, (7, 5), window=0) == pytest.approx(0.9)
    assert depth_at(depth, (6, 5), window=1) == pytest.approx(0.9)  # the neighbour
    assert np.isnan(depth_at(depth, (4, 5), window=1))  # nothing valid within 1 px
    mask = np.zeros((10, 10), bool)
    mask[5, 2] = True
    assert depth_at(depth, (4, 5), window=2, mask=mask) == pytest.approx(0.5)


def test_policy_action_on_a_fronto_parallel_plane():
    """A plane at 0.8 m translated by (6, -4) px: the 3D action is that translation at that depth."""
    h, w = 48, 64
    depth = np.full((h, w), 0.8, np.float32)
    mask = np.zeros((h, w), bool)
    mask[10:30, 10:40] = True
    rgb = np.zeros((h, w, 3), np.uint8)
    policy = CorrespondencePolicy(FixedFlowModel((6.0, -4.0)), PolicyConfig(confidence="none", selection=SelectionConfig(erode=0)))
    a = policy.act(rgb, depth, rgb, K, object_mask=mask)
    assert a.valid and not a.done
    assert mask[int(a.pick_px[1]), int(a.pick_px[0])]
    np.testing.assert_allclose(a.place_px - a.pick_px, [6.0, -4.0], atol=1e-5)
    np.testing.assert_allclose(a.place_xyz - a.pick_xyz, [6.0 * 0.8 / K[0], -4.0 * 0.8 / K[1], 0.0], atol=1e-6)
    np.testing.assert_allclose(a.pick_xyz, lift(a.pick_px, 0.8, K))


def test_policy_uses_goal_depth_for_the_place_point():
    h, w = 32, 32
    depth = np.full((h, w), 0.8, np.float32)
    goal_depth = np.full((h, w), 0.75, np.float32)
    rgb = np.zeros((h, w, 3), np.uint8)
    policy = CorrespondencePolicy(FixedFlowModel((3.0, 0.0)), PolicyConfig(confidence="none"))
    a = policy.act(rgb, depth, rgb, (50.0, 50.0, 15.5, 15.5), goal_depth=goal_depth)
    assert a.pick_xyz[2] == pytest.approx(0.8) and a.place_xyz[2] == pytest.approx(0.75)


def test_policy_stops_when_nothing_moves():
    h, w = 32, 32
    depth = np.full((h, w), 0.8, np.float32)
    rgb = np.zeros((h, w, 3), np.uint8)
    a = CorrespondencePolicy(FixedFlowModel((0.5, 0.5)), PolicyConfig(stop_px=2.0)).act(rgb, depth, rgb, K)
    assert a.done and a.displacement_px == pytest.approx(np.hypot(0.5, 0.5), abs=1e-5)


def test_cycle_confidence_of_a_consistent_model_is_one():
    rgb = np.zeros((16, 16, 3), np.uint8)

    flow, conf = CorrespondencePolicy(FixedFlowModel((0.0, 0.0)), PolicyConfig(confidence="cycle")).correspondence(rgb, rgb)
    assert flow.shape == (16, 16, 2) and np.allclose(conf, 1.0)
    model = FixedFlowModel((0.0, 0.0))
    _, conf = CorrespondencePolicy(model, PolicyConfig(confidence="model")).correspondence(rgb, rgb)
    np.testing.assert_allclose(conf, model.predict(rgb, rgb).confidence[0].numpy())  # the model's calibrated confidence

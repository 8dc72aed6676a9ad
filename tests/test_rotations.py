"""Test-time rotations (doduo.rotations): the turn's convention, the mapping of flows back into the target's
pixels, the per-pixel choice, and a camera roll of 45 degrees found by the default model only with them."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from skimage.data import coffee

import doduo
from doduo.results import FlowResult
from doduo.rotations import _turn, most_confident, rotate_image, rotation_angles, unrotate


def test_angles_and_their_checks():
    assert rotation_angles(1) == (0.0,) and rotation_angles(4) == (0.0, 90.0, 180.0, 270.0)
    assert len(rotation_angles(8)) == 8 and rotation_angles(8)[1] == 45.0
    for bad in (0, -2, 2.5, True):
        with pytest.raises(ValueError, match="test_rotations must be a positive integer"):
            rotation_angles(bad)
    with pytest.raises(ValueError, match="test_rotations"):
        doduo.load("zero", test_rotations=0)


def test_a_quarter_turn_is_counter_clockwise_on_screen():
    x = torch.zeros(1, 1, 9, 9)
    x[0, 0, 4, 7] = 1.0  # right of the centre (4, 4)
    turned = rotate_image(x, 90.0)
    assert turned[0, 0, 1, 4] == pytest.approx(1.0, abs=1e-5)  # now above it (image y points down)
    torch.testing.assert_close(turned, torch.rot90(x, 1, dims=(2, 3)), atol=1e-5, rtol=0)
    p = torch.tensor([[7.0, 4.0], [2.0, 6.5]])
    torch.testing.assert_close(_turn(_turn(p, 33.0, (9, 9)), -33.0, (9, 9)), p, atol=1e-5, rtol=0)


def test_unrotate_maps_flows_into_the_targets_pixels():
    h, w = 16, 20
    zero = torch.zeros(1, 2, h, w)
    fwd, bwd = unrotate(FlowResult(flow=zero.clone()), FlowResult(flow=zero.clone()), 90.0)
    # zero flow into the turned target: p lands at p there, i.e. at turn(p, -90) in the target
    p = torch.tensor([3.0, 5.0])
    want = _turn(p, -90.0, (h, w)) - p
    torch.testing.assert_close(fwd.flow[0, :, 5, 3], want, atol=1e-5, rtol=0)
    # and the backward flow of a target pixel q goes to turn(q, 90) (zero backward flow there)
    q = torch.tensor([10.0, 8.0])
    torch.testing.assert_close(bwd.flow[0, :, 8, 10], _turn(q, 90.0, (h, w)) - q, atol=1e-5, rtol=0)


def test_most_confident_chooses_per_pixel():
    a = FlowResult(flow=torch.zeros(1, 2, 2, 2), confidence=torch.tensor([[[0.9, 0.1], [0.5, 0.5]]]),
                   visible=torch.ones(1, 2, 2, dtype=torch.bool))
    b = FlowResult(flow=torch.ones(1, 2, 2, 2), confidence=torch.tensor([[[0.2, 0.8], [0.4, 0.6]]]),
                   visible=torch.zeros(1, 2, 2, dtype=torch.bool))
    whole = most_confident([a, b])  # mean confidence 0.5 each: the first wins the tie
    assert torch.equal(whole.flow, a.flow) and torch.equal(whole.confidence, a.confidence)
    b.confidence[0, 1, 1] = 0.7  # now b's mean is higher: b everywhere
    assert torch.equal(most_confident([a, b]).flow, b.flow)
    b.confidence[0, 1, 1] = 0.6
    best = most_confident([a, b], per="pixel")
    with pytest.raises(ValueError, match="rotation_choice must be one of image, pixel"):
        most_confident([a, b], per="both")
    assert best.flow[0, 0].tolist() == [[0.0, 1.0], [0.0, 1.0]] and best.flow[0, 1].tolist() == [[0.0, 1.0], [0.0, 1.0]]
    torch.testing.assert_close(best.confidence[0], torch.tensor([[0.9, 0.8], [0.5, 0.6]]))
    assert best.visible[0].tolist() == [[True, False], [True, False]]


def test_a_45_degree_roll_is_found_with_eight_rotations():
    img = cv2.resize(coffee(), (240, 192), interpolation=cv2.INTER_AREA)
    m = cv2.getRotationMatrix2D((119.5, 95.5), 45.0, 1.0)  # source -> target, about the centre
    target = cv2.warpAffine(img, m, (240, 192), flags=cv2.INTER_LINEAR)
    ys, xs = np.mgrid[36:156:6, 48:192:6]
    pts = np.stack([xs.ravel(), ys.ravel()], -1).astype(np.float32)
    truth = pts @ m[:, :2].T + m[:, 2]
    inside = np.all((truth >= 2) & (truth <= [237, 189]), 1)
    pts, truth = pts[inside], truth[inside]
    plain, turned = doduo.load(), doduo.load(test_rotations=8)
    err = {name: np.linalg.norm(model.match(img, target, pts).points.numpy() - truth, axis=1)
           for name, model in (("plain", plain), ("turned", turned))}
    assert (err["turned"] < 4).mean() > 0.7 and (err["turned"] < 4).mean() > (err["plain"] < 4).mean() + 0.3
    res = turned.predict(img, target)
    assert res.flow.shape == (1, 2, 192, 240) and res.confidence.shape == (1, 192, 240) and res.visible.dtype == torch.bool
    torch.testing.assert_close(turned.flow(img, target), res.flow)

"""Test-time rotations (doduo.rotations): the turn's convention, the mapping of flows back into the target's
pixels, the per-pixel choice, the gate and the margin, and a camera roll of 45 degrees found by the default model only with them."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from skimage.data import coffee

import doduo
from doduo.results import FlowResult
from doduo.rotations import _turn, check_gate, gate_confidence, gate_pixels, most_confident, rotate_image, rotation_angles, unrotate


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
    # the coarse flows (cells of 4 px) the same way, at the cells' centres: cell (1, 2) is centred at pixel (5.5, 9.5)
    cells = torch.zeros(1, 2, h // 4, w // 4)
    fwd, bwd = unrotate(*(FlowResult(flow=zero.clone(), coarse_flow=cells.clone(), stride=(4, 4)) for _ in range(2)), 90.0)
    c = torch.tensor([5.5, 9.5])
    torch.testing.assert_close(fwd.coarse_flow[0, :, 2, 1], _turn(c, -90.0, (h, w)) - c, atol=1e-5, rtol=0)
    torch.testing.assert_close(bwd.coarse_flow[0, :, 2, 1], _turn(c, 90.0, (h, w)) - c, atol=1e-5, rtol=0)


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


def _judged(flow: float, conf: list) -> FlowResult:
    c = torch.tensor(conf).view(2, 1, 2)  # [B=2, H=1, W=2]
    return FlowResult(flow=torch.full((2, 2, 1, 2), flow), confidence=c, visible=c > 0.5)


def test_the_gate_keeps_sure_images_and_the_margin_asks_for_a_clear_win():
    plain = _judged(0.0, [[0.3, 0.3], [0.05, 0.05]])  # image 0 sure at gate 0.2 (mean 0.3), image 1 not (0.05)
    turned = _judged(1.0, [[0.9, 0.9], [0.12, 0.12]])  # more confident on both images
    picked = most_confident([plain, turned], gate=0.2)
    assert picked.flow[0].eq(0).all() and picked.flow[1].eq(1).all()  # sure image kept, the other turned
    torch.testing.assert_close(picked.confidence[1], turned.confidence[1])
    assert most_confident([plain, turned]).flow.eq(1).all()  # no gate: both turned
    kept = most_confident([plain, turned], gate=0.2, margin=0.1)  # 0.12 beats 0.05 by 0.07 only
    assert kept.flow.eq(0).all() and torch.equal(kept.confidence, plain.confidence)
    per_pixel = most_confident([plain, turned], per="pixel", gate=0.2, margin=0.05)
    assert per_pixel.flow[0].eq(0).all() and per_pixel.flow[1].eq(1).all()
    for gate, margin in ((1.5, 0.0), (-0.1, 0.0), (0.2, 2.0), ("0.2", 0.0)):
        with pytest.raises(ValueError, match="rotation_gate|rotation_margin"):
            check_gate(gate, margin)
    with pytest.raises(ValueError, match="rotation_gate"):
        doduo.load("zero", test_rotations=8, rotation_gate=2.0)


def test_a_sure_pair_costs_one_prediction_under_the_gate():
    img = cv2.resize(coffee(), (160, 128), interpolation=cv2.INTER_AREA)
    shifted = np.roll(img, 4, axis=1)
    model = doduo.load(test_rotations=8, rotation_gate=0.1, rotation_margin=0.1)
    calls = []
    original = model._predict_bidirectional
    model._predict_bidirectional = lambda a, b: calls.append(1) or original(a, b)
    res = model.predict(img, shifted)
    assert len(calls) == 1 and float(res.confidence.mean()) >= 0.1  # sure: the turns were not tried
    hyps = model.rotation_hypotheses(img, shifted)
    assert len(hyps) == 8 and torch.equal(hyps[0].flow, res.flow)  # the plain hypothesis is the prediction
    torch.testing.assert_close(most_confident(hyps, gate=0.1, margin=0.1).flow, res.flow)


def test_a_45_degree_roll_is_found_with_eight_rotations():
    img = cv2.resize(coffee(), (240, 192), interpolation=cv2.INTER_AREA)
    m = cv2.getRotationMatrix2D((119.5, 95.5), 45.0, 1.0)  # source -> target, about the centre
    target = cv2.warpAffine(img, m, (240, 192), flags=cv2.INTER_LINEAR)
    ys, xs = np.mgrid[36:156:6, 48:192:6]
    pts = np.stack([xs.ravel(), ys.ravel()], -1).astype(np.float32)
    truth = pts @ m[:, :2].T + m[:, 2]
    inside = np.all((truth >= 2) & (truth <= [237, 189]), 1)
    pts, truth = pts[inside], truth[inside]
    plain, turned = doduo.load(test_rotations=1), doduo.load(test_rotations=8, rotation_gate=None, rotation_margin=0.0)
    err = {name: np.linalg.norm(model.match(img, target, pts).points.numpy() - truth, axis=1)
           for name, model in (("plain", plain), ("turned", turned))}
    assert (err["turned"] < 4).mean() > 0.7 and (err["turned"] < 4).mean() > (err["plain"] < 4).mean() + 0.3
    res = turned.predict(img, target)
    assert res.flow.shape == (1, 2, 192, 240) and res.confidence.shape == (1, 192, 240) and res.visible.dtype == torch.bool
    torch.testing.assert_close(turned.flow(img, target), res.flow)


def test_the_frames_path_tries_the_turns_of_frames_the_gate_is_unsure_of():
    img = cv2.resize(coffee(), (160, 128), interpolation=cv2.INTER_AREA)
    m = cv2.getRotationMatrix2D((79.5, 63.5), 90.0, 1.0)  # a quarter roll: the plain flow is unsure (gate 0.08)
    rolled, shifted = cv2.warpAffine(img, m, (160, 128), flags=cv2.INTER_LINEAR), np.roll(img, 3, axis=1)
    pts = np.array([[60.0, 50.0], [90.0, 70.0], [80.0, 40.0]], np.float32)
    model = doduo.load(test_rotations=8, rotation_gate=0.1, rotation_margin=0.1)
    both = list(model.match_frames_with_backward(img, [rolled, shifted], pts))
    for (there, back), frame in zip(both, (rolled, shifted)):  # the same matches as the pairs path
        single = model.match(img, frame, pts)
        torch.testing.assert_close(there.points, single.points, atol=1e-3, rtol=0)
        torch.testing.assert_close(there.confidence, single.confidence, atol=1e-4, rtol=0)
    truth = pts @ m[:, :2].T + m[:, 2]
    assert np.linalg.norm(both[0][0].points.numpy() - truth, axis=1).max() < 4  # the roll was found
    assert np.linalg.norm(both[0][1].points.numpy() - pts, axis=1).max() < 4  # and its backward flow returns


def test_the_gate_reads_the_dense_confidence_at_every_8th_pixel():
    img = cv2.resize(coffee(), (160, 128), interpolation=cv2.INTER_AREA)
    target = np.roll(img, 5, axis=0)
    plain = doduo.load(test_rotations=1).predict(img, target)
    g = float(gate_confidence(plain.confidence)[0])  # the dense confidence at rows and columns 4, 12, 20, ...
    assert gate_pixels(128, 160).shape == (16 * 20, 2) and gate_pixels(128, 160)[21].tolist() == [12.0, 12.0]
    for gate, turns in ((g - 2e-3, False), (g + 2e-3, True)):  # the pairs path's own reading agrees to 2e-3
        model = doduo.load(test_rotations=8, rotation_gate=gate, rotation_margin=0.1)
        calls = []
        original = model._predict_bidirectional
        model._predict_bidirectional = lambda a, b: calls.append(1) or original(a, b)
        model.predict(img, target)
        assert (len(calls) == 8) == turns

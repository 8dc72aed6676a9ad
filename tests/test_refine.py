"""The DIS refinement (``doduo.load(refine="dis")``, the default of ``doduo``): it starts from the model's
flow, corrects a coarse flow to the pixel, keeps the interface's contract and is named, loaded and
refused as documented."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from skimage.data import coffee

from fakes import FixedFlowModel

import doduo
from doduo.eval.fingerprint import model_sha256
from doduo.model import DoduoModel
from doduo.track.tracker import working_side
from doduo.refine import DISRefiner, add_refinement, make_refiner

H, W, SHIFT = 96, 160, 80  # half the width: DIS alone loses it (measured median error 32 px)


def shifted_gray() -> tuple[np.ndarray, np.ndarray]:
    """Grayscale uint8 [H, W] pair whose content moves by +SHIFT px in x (a source pixel x is at x + SHIFT)."""
    img = cv2.cvtColor(coffee(), cv2.COLOR_RGB2GRAY)
    return (np.ascontiguousarray(img[100:100 + H, 250:250 + W]),
            np.ascontiguousarray(img[100:100 + H, 250 - SHIFT:250 - SHIFT + W]))


def inner_error(flow: np.ndarray) -> np.ndarray:
    """|flow - (SHIFT, 0)| [h, w] on source pixels whose target is inside, away from the borders."""
    inner = flow[16:-16, 8:W - SHIFT - 8]  # [h, w, 2]
    return np.hypot(inner[..., 0] - SHIFT, inner[..., 1])


def test_a_coarse_flow_is_refined_to_the_pixel_where_dis_alone_fails():
    a, b = shifted_gray()
    alone = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM).calc(a, b, None)
    assert np.median(inner_error(alone)) > 10  # the motion is too large for DIS's coarse-to-fine search
    coarse = np.zeros((H, W, 2), np.float32)
    coarse[..., 0], coarse[..., 1] = SHIFT + 5, -4  # off by (5, -4) px: what a 1/8-grid flow gets wrong
    refined = DISRefiner()(a, b, coarse)
    assert refined.shape == (H, W, 2) and refined.dtype == np.float32
    assert np.median(inner_error(refined)) < 0.05 and (inner_error(refined) < 1).mean() > 0.95
    assert coarse[0, 0, 0] == SHIFT + 5  # the caller's flow is not overwritten


def test_refiner_settings_and_inputs_are_checked():
    a, b = shifted_gray()
    with pytest.raises(ValueError, match="must be"):
        DISRefiner()(a, b[:, :-1], np.zeros((H, W, 2), np.float32))
    with pytest.raises(ValueError, match="must be"):
        DISRefiner()(a, b, np.zeros((H, W, 3), np.float32))
    for bad in ({"preset": "fine"}, {"variational_iterations": -1}, {"patch_size": 0}, {"finest_scale": 1.5}):
        with pytest.raises(ValueError) as exc:
            DISRefiner(**bad)
        assert "\n" not in str(exc.value)
    assert make_refiner(None) is None and make_refiner("none") is None and make_refiner("dis") == DISRefiner()
    with pytest.raises(ValueError, match="unknown refine='fine'; use one of dis"):
        make_refiner("fine")


def test_refined_model_is_dis_from_the_base_flow():
    model = add_refinement(FixedFlowModel((SHIFT + 5.0, -4.0)))  # a constant coarse guess, refined
    base_name = FixedFlowModel.name
    a, b = (np.repeat(x[..., None], 3, axis=2) for x in shifted_gray())  # RGB copies of the gray pair
    res = model.predict(a, b)
    want = DISRefiner()(*shifted_gray(), np.broadcast_to(np.array([SHIFT + 5.0, -4.0], np.float32), (H, W, 2)))
    np.testing.assert_allclose(res.flow[0].permute(1, 2, 0).numpy(), want, atol=1e-5)
    assert np.median(inner_error(want)) < 0.05
    assert model.name == f"{base_name}+dis" and model.refine_size(H, W) == (H, W)
    with pytest.raises(ValueError, match="already has a refinement stage"):
        add_refinement(model)
    fwd, bwd = model.predict_bidirectional(a, b)
    torch.testing.assert_close(fwd.flow, res.flow)
    torch.testing.assert_close(bwd.flow, model.flow(b, a))
    m = model.match(a, b, [[20.0, 40.0]])
    assert abs(float(m.points[0, 0]) - (20 + SHIFT)) < 0.1 and abs(float(m.points[0, 1]) - 40) < 0.1


def test_fingerprint_tells_refined_models_apart():
    base, refined, other = FixedFlowModel((1.0, 0.0)), add_refinement(FixedFlowModel((1.0, 0.0))), FixedFlowModel((1.0, 0.0))
    other.refiner = DISRefiner(variational_iterations=0)
    bounded = add_refinement(FixedFlowModel((1.0, 0.0)))
    bounded.refine_max_side = 64
    assert len({model_sha256(base), model_sha256(refined), model_sha256(other), model_sha256(bounded)}) == 4
    assert model_sha256(refined) == model_sha256(add_refinement(FixedFlowModel((1.0, 0.0))))


def test_load_refines_the_default_and_nothing_else(loaded_model, tmp_path):
    default = loaded_model("doduo")
    assert isinstance(default, DoduoModel) and default.refiner == DISRefiner() and default.name == "doduo+dis"
    network = loaded_model("doduo", refine=None)
    assert isinstance(network, DoduoModel) and network.name == "doduo" and network.refiner is None
    assert loaded_model("dis").refiner is None
    img = np.ascontiguousarray(coffee()[:100, :130])  # not multiples of 16: the network runs resized
    from doduo.hub import get_spec

    same_network = loaded_model("doduo", refine=None, **get_spec("doduo").refined_options)  # the default's network size
    res, raw = default.predict(img, img), same_network.predict(img, img)
    assert res.flow.shape == (1, 2, 100, 130) and res.working_size == raw.working_size == (96, 128)
    torch.testing.assert_close(res.coarse_flow, raw.coarse_flow)  # the network's grid flow, before refinement
    from doduo.pretrained import bundled_weights

    assert doduo.load(str(bundled_weights())).refiner is None  # a weights file: the network's own flow
    assert doduo.load("farneback", refine="dis").refiner == DISRefiner()  # any model can be refined
    with pytest.raises(ValueError, match="unknown refine='yes'"):
        doduo.load("doduo", refine="yes")


def test_cli_refine_option(tmp_path, capsys):
    from doduo.cli import main

    assert main(["export", "-o", str(tmp_path / "net.onnx"), "--refine", "dis"]) == 1
    assert "drop --refine" in capsys.readouterr().err and not (tmp_path / "net.onnx").exists()
    with pytest.raises(SystemExit):
        main(["match", "a.png", "b.png", "-o", str(tmp_path / "out"), "--refine", "fine"])
    assert "invalid choice: 'fine'" in capsys.readouterr().err


def test_refined_model_keeps_its_own_resolution_policy():
    """A tracker's ``max_side`` (set on the model it is given) bounds the refined model's work in every path."""
    model = add_refinement(FixedFlowModel((SHIFT / 2 + 3.0, -2.0)))  # a guess in working pixels of the half size
    a, b = (np.repeat(x[..., None], 3, axis=2) for x in shifted_gray())
    model.refine_max_side = W // 2
    fwd, bwd = model.predict_bidirectional(a, b)
    assert fwd.working_size == bwd.working_size == (H // 2, W // 2) and fwd.flow.shape == (1, 2, H, W)
    assert model.predict(a, b).working_size == (H // 2, W // 2)
    (there, back), = model.match_frames_with_backward(a, [b], [[20.0, 40.0]])
    assert abs(float(there.points[0, 0]) - (20 + SHIFT)) < 1.0
    torch.testing.assert_close(back.points, model.match(b, a, there.points).points, atol=1e-3, rtol=0)


def test_frames_path_equals_the_pair_path(loaded_model):
    """``predict_frames_bidirectional`` (the query encoded once) gives each pair's ``predict_bidirectional``."""
    img = cv2.resize(coffee(), (160, 128), interpolation=cv2.INTER_AREA)
    # six frames: one full batch of frame_batch = 4 and a partial one, each split back into its frames, in order
    frames = [np.roll(img, (3 * k - 6, 5 + 2 * k), axis=(0, 1)) for k in range(6)]
    for model in (loaded_model("doduo"), loaded_model("doduo", refine=None)):
        many = list(model.predict_frames_bidirectional(img, frames))
        assert len(many) == 6
        for (fwd, bwd), frame in zip(many, frames):
            one_fwd, one_bwd = model.predict_bidirectional(img, frame)
            torch.testing.assert_close(fwd.flow, one_fwd.flow, atol=2e-3, rtol=0)
            torch.testing.assert_close(bwd.flow, one_bwd.flow, atol=2e-3, rtol=0)
            torch.testing.assert_close(fwd.coarse_flow, one_fwd.coarse_flow, atol=2e-3, rtol=0)
            torch.testing.assert_close(fwd.confidence, one_fwd.confidence, atol=2e-3, rtol=0)
            assert fwd.flow.shape[0] == 1 and fwd.working_size == one_fwd.working_size == (128, 160)
    with pytest.raises(ValueError, match="differs from the query"):
        list(loaded_model("doduo").predict_frames_bidirectional(img, [img[:64]]))


def test_tracking_path_judges_the_points_as_the_dense_result_would(loaded_model):
    """``match_frames_with_backward`` of the refined default judges only its points, with the values that
    ``predict_frames_bidirectional`` then ``match_from`` give (dense judgement sampled at the points),
    in input pixels of a frame larger than the working size."""
    img = cv2.resize(coffee(), (320, 256), interpolation=cv2.INTER_AREA)
    frames = [np.roll(img, (2 * k - 3, 4 + 3 * k), axis=(0, 1)) for k in range(5)]
    points = [[10.0, 12.0], [160.4, 128.6], [300.0, 240.0], [0.0, 255.0], [77.5, 31.5]]
    model = loaded_model("doduo")
    with working_side(model, 160):  # as a tracker sets it: the refinement at 160x128, the results at 320x256
        assert model.refine_size(256, 320) == (128, 160) and model.working_size(256, 320) == (128, 160)
        sparse = list(model.match_frames_with_backward(img, frames, points))
        dense = list(model.predict_frames_bidirectional(img, frames))
    assert len(sparse) == len(dense) == 5
    for (there, back), (fwd, bwd) in zip(sparse, dense):
        want = model.match_from(fwd, points)
        torch.testing.assert_close(there.points, want.points, atol=1e-4, rtol=0)
        torch.testing.assert_close(there.confidence, want.confidence, atol=1e-4, rtol=0)
        assert torch.equal(there.visible, want.visible)
        home = model._match_from(bwd, there.points)
        torch.testing.assert_close(back.points, home.points, atol=1e-4, rtol=0)
        torch.testing.assert_close(back.confidence, home.confidence, atol=1e-4, rtol=0)
        assert torch.equal(back.visible, home.visible)
    for k, (there, _) in enumerate(sparse):  # inner points follow the roll (+4 + 3k, 2k - 3), judged right
        for i in (1, 4):
            np.testing.assert_allclose(there.points[i].numpy(), np.array(points[i]) + (4 + 3 * k, 2 * k - 3), atol=1.0)
            assert there.visible[i] and float(there.confidence[i]) > 0.5


def test_a_weights_file_loads_as_the_default_ships():
    """``load_as_default``: the bundled weights file becomes ``doduo.load()`` itself (refinement, working size,
    test-time rotations and the calibration the rotation gate reads), where a plain load of the file gets the
    generic calibration."""
    from doduo.loading import load_as_default
    from doduo.pretrained import DEFAULT_ROTATIONS, bundled_weights

    default, same = doduo.load(), load_as_default(bundled_weights())
    assert same.calibration == default.calibration != doduo.load(str(bundled_weights()), refine="dis").confidence_calibration
    assert all(getattr(same, k) == v for k, v in DEFAULT_ROTATIONS.items()) and same.refiner == DISRefiner()
    img = np.ascontiguousarray(coffee()[:96, :128])
    a, b = default.predict(img, np.roll(img, 6, axis=1)), same.predict(img, np.roll(img, 6, axis=1))
    assert torch.equal(a.flow, b.flow) and torch.equal(a.confidence, b.confidence)

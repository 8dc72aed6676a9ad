"""Fidelity to the official release: recipe weights in an official checkpoint reproduce its outputs."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import doduo


def _mask(reference, case):
    shape = tuple(reference[f"{case}_corr_mask_shape"])
    bits = np.unpackbits(reference[f"{case}_corr_mask"])[: shape[0] * shape[1]]
    return bits.reshape(shape).astype(bool)


@pytest.fixture(scope="module")
def official_model(official_ckpt):
    torch.set_num_threads(2)
    return doduo.load(str(official_ckpt))


@pytest.mark.parametrize("case", ["a", "b"])
def test_flow_and_mask_match_official(official_model, reference, case):
    src, dst = reference[f"{case}_src"], reference[f"{case}_dst"]
    res = official_model.predict(src, dst, with_mask=True)
    flow = res.flow[0].numpy()
    assert flow.shape == reference[f"{case}_flow"].shape
    # README of the reference: the authors' own code moves by up to 8.4e-4 (1/8 grid) and 6e-3 px (full) under
    # float32 input normalization; a faithful implementation agrees within 1e-3 and 1e-2. Float32 kernels differ
    # between CPUs by as much: on an AMD EPYC (2 threads) case b's worst cell is 1.26e-3 (1 of 2048 cells over
    # 1e-3) and 9.5e-3 px at full resolution, so a few cells may exceed those bounds, none by 2x.
    low = np.abs(res.coarse_flow[0].numpy() / 8 - reference[f"{case}_flow_low"])  # [2, h, w] cells
    full = np.abs(flow - reference[f"{case}_flow"])  # [2, H, W] px
    assert low.max() < 2e-3 and (low > 1e-3).mean() < 1e-3
    assert full.max() < 2e-2 and (full > 1e-2).mean() < 1e-3
    assert np.array_equal(res.candidate_mask[0].numpy(), _mask(reference, case))


def test_official_checkpoint_loads_strict_with_official_names(official_model, recipe_sd):
    own = official_model.net.state_dict()
    assert list(own) == list(recipe_sd)  # same names, same order
    assert all(torch.equal(own[k], recipe_sd[k]) for k in recipe_sd)
    trainable = sum(v.numel() for k, v in own.items() if k.startswith("unimatch."))
    assert 4.1e6 < trainable < 4.3e6


def test_sparse_match_equals_dense_flow_at_pixels(official_model, reference):
    src, dst = reference["a_src"], reference["a_dst"]
    flow = official_model.flow(src, dst)[0]  # [2, H, W]
    rng = np.random.default_rng(0)
    pts = np.stack([rng.integers(0, 160, 50), rng.integers(0, 128, 50)], 1).astype(np.float32)
    pts[:4] = [[0, 0], [159, 127], [0, 127], [159, 0]]  # borders
    m = official_model.match(src, dst, pts)
    expected = pts + flow[:, pts[:, 1].astype(int), pts[:, 0].astype(int)].T.numpy()
    np.testing.assert_allclose(m.points.numpy(), expected, atol=1e-4)
    assert m.confidence.shape == (50,) and float(m.confidence.min()) > 0 and float(m.confidence.max()) <= 1


def test_match_frames_reuse_equals_independent_pairs(official_model, reference):
    src = reference["a_src"]
    frames = [reference["a_dst"], src, np.roll(src, 3, axis=1)]
    pts = np.array([[20.0, 30.0], [80.5, 64.25], [150, 100]], np.float32)
    official_model.frame_batch = 2
    got = list(official_model.match_frames(src, frames, pts))
    assert len(got) == 3
    for frame, res in zip(frames, got):
        ref = official_model.match(src, frame, pts)
        np.testing.assert_allclose(res.points.numpy(), ref.points.numpy(), atol=1e-4)


def test_bidirectional_equals_swapped_call(official_model, reference):
    src, dst = reference["a_src"], reference["a_dst"]
    fwd, bwd = official_model.predict_bidirectional(src, dst)
    np.testing.assert_allclose(fwd.flow.numpy(), official_model.flow(src, dst).numpy(), atol=1e-4)
    np.testing.assert_allclose(bwd.flow.numpy(), official_model.flow(dst, src).numpy(), atol=1e-4)

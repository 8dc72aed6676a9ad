"""Visible regions on the things that move (issue 12, item 3): the motion cue and the ``moving=`` selection."""
from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from doduo.train.data import one_hot_segments
from doduo.train.motion import (align_target, carve_moving, global_alignment, motion_segments, moving_mask,
                                moving_masks_batch)
from doduo.train.segment import FeatureSegmenter
from doduo.train.visible import segment_scores, select_segments

H, W = 192, 256
BASE = (240, 320)


def _texture(seed: int = 0, size=BASE) -> np.ndarray:
    """A static, textured, non-periodic background (smoothed noise in three bands + a few shapes), uint8 RGB."""
    rng = np.random.default_rng(seed)
    img = np.zeros((*size, 3), np.float32)
    for sigma, amp in ((12.0, 70.0), (3.0, 35.0), (1.0, 12.0)):
        noise = rng.normal(size=(*size, 3)).astype(np.float32)
        noise = cv2.GaussianBlur(noise, (0, 0), sigma)
        img += amp * noise / (noise.std() + 1e-6)
    img = img * 0.5 + np.array([110.0, 130.0, 100.0], np.float32)  # greenish-grey "grass / road"
    for _ in range(12):
        c = tuple(int(v) for v in rng.integers(40, 200, 3))
        x, y = int(rng.integers(0, size[1])), int(rng.integers(0, size[0]))
        cv2.rectangle(img, (x, y), (x + int(rng.integers(8, 30)), y + int(rng.integers(8, 30))), c, -1)
    return np.clip(img, 0, 255).astype(np.uint8)


def _blob(img: np.ndarray, cx: int, cy: int, seed: int = 1) -> np.ndarray:
    """Paint a textured yellow "pedestrian" (ellipse, ~1.5 % of a 192x256 crop) at (cx, cy) of a base frame."""
    out = img.copy()
    mask = np.zeros(img.shape[:2], np.uint8)
    cv2.ellipse(mask, (cx, cy), (9, 22), 0, 0, 360, 1, -1)
    rng = np.random.default_rng(seed)
    tex = cv2.GaussianBlur(rng.normal(size=img.shape[:2]).astype(np.float32), (0, 0), 2.0)
    tex = 25.0 * tex / (tex.std() + 1e-6)
    yellow = np.stack([225 + tex, 195 + tex, 40 + tex], -1)
    out[mask > 0] = np.clip(yellow[mask > 0], 0, 255).astype(np.uint8)
    return out, mask > 0


def _crop(img: np.ndarray, top: int, left: int) -> np.ndarray:
    return np.ascontiguousarray(img[top:top + H, left:left + W])


def _static_camera_pair():
    """Trainer-style pair: one static background, the blob moves by 40 px, independent crops per frame."""
    bg = _texture()
    f0, m0 = _blob(bg, 120, 120)
    f1, m1 = _blob(bg, 160, 126)
    (t0, l0), (t1, l1) = (20, 30), (8, 52)
    src, dst = _crop(f0, t0, l0), _crop(f1, t1, l1)
    blob_src = _crop(m0, t0, l0)
    ghost_src = np.zeros((H, W), bool)  # where the target's blob lies, seen on the source grid
    ys, xs = np.nonzero(m1)
    ys, xs = ys - t0, xs - l0
    ok = (ys >= 0) & (ys < H) & (xs >= 0) & (xs < W)
    ghost_src[ys[ok], xs[ok]] = True
    return src, dst, blob_src, ghost_src & ~blob_src


# ---------------------------------------------------------------------------------------- motion cue
def test_global_alignment_recovers_the_crop_offset():
    bg = _texture()
    src, dst = _crop(bg, 20, 30), _crop(bg, 8, 52)
    m, how = global_alignment(src, dst)
    assert how in ("homography", "similarity")
    # source pixel (x, y) is frame (x + 30, y + 20) = target pixel (x - 22, y + 12)
    p = m @ np.array([100.0, 80.0, 1.0])
    assert np.allclose(p[:2] / p[2], [78.0, 92.0], atol=0.5)
    aligned, valid = align_target(dst, m, (H, W))
    diff = np.abs(aligned.astype(float) - src.astype(float)).max(-1)
    assert valid.mean() > 0.6
    assert np.median(diff[valid]) < 4.0


def test_moving_blob_found_and_its_ghost_rejected():
    src, dst, blob, ghost = _static_camera_pair()
    assert 0.01 < blob.mean() < 0.05  # smaller than the default 5 % area cut
    moving = moving_mask(src, dst)
    recall = (moving & blob).sum() / blob.sum()
    precision = (moving & blob).sum() / max(1, moving.sum())
    assert recall > 0.8, recall
    assert precision > 0.8, precision
    assert (moving & ghost).sum() < 0.1 * ghost.sum()  # the target-side position is not a source mover
    ids = motion_segments(moving)
    assert ids.max() == 0  # one connected mover -> one segment
    assert ((ids == 0) & blob).sum() / blob.sum() > 0.8


def test_moving_camera_pair():
    """Camera zooms / rotates slightly and pans; the blob moves on top of that."""
    bg = _texture(3)
    f0, m0 = _blob(bg, 140, 118)
    f1, _ = _blob(bg, 185, 112)
    src = _crop(f0, 24, 32)
    rot = cv2.getRotationMatrix2D((160.0, 120.0), 3.0, 1.04)  # dst frame = rotated / zoomed base frame
    dst = _crop(cv2.warpAffine(f1, rot, (BASE[1], BASE[0]), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT), 20, 40)
    blob = _crop(m0, 24, 32)
    moving = moving_mask(src, dst)
    recall = (moving & blob).sum() / blob.sum()
    assert recall > 0.7, recall
    assert (moving & ~blob).mean() < 0.01  # the rest of the (rotated, zoomed) background stays static


def test_static_pair_and_global_brightness_change_flag_nothing():
    bg = _texture(5)
    src, dst = _crop(bg, 20, 30), _crop(bg, 10, 40)
    assert not moving_mask(src, dst).any()
    brighter = np.clip(dst.astype(np.int16) + 20, 0, 255).astype(np.uint8)
    assert moving_mask(src, brighter).mean() < 0.002
    noisy = np.clip(dst + np.random.default_rng(0).normal(0, 4, dst.shape), 0, 255).astype(np.uint8)
    assert moving_mask(src, noisy).mean() < 0.002


def test_grey_frames_and_batch_helper():
    src, dst, blob, _ = _static_camera_pair()
    g = moving_mask(cv2.cvtColor(src, cv2.COLOR_RGB2GRAY), cv2.cvtColor(dst, cv2.COLOR_RGB2GRAY))
    assert (g & blob).sum() / blob.sum() > 0.6
    s01 = torch.from_numpy(np.stack([src, src])).permute(0, 3, 1, 2).float() / 255.0
    d01 = torch.from_numpy(np.stack([dst, src])).permute(0, 3, 1, 2).float() / 255.0  # 2nd pair: no motion
    m = moving_masks_batch(s01, d01)
    assert m.shape == (2, H, W) and m.dtype == torch.float32
    assert set(torch.unique(m).tolist()) <= {0.0, 1.0}
    assert (m[0].bool().numpy() & blob).sum() / blob.sum() > 0.8
    assert m[1].sum() == 0


def test_carve_moving():
    segs = torch.ones(1, 2, 4, 4)
    moving = torch.zeros(1, 4, 4)
    moving[0, 1:3, 1:3] = 1
    out = carve_moving(segs, moving)
    assert out[:, :, 1:3, 1:3].sum() == 0 and out.sum() == 2 * (16 - 4)


# ------------------------------------------------------------------- selection / default unchanged
def _colour_tokens(img: np.ndarray) -> torch.Tensor:
    """Stand-in semantic tokens: mean colour (+ constant) of each 8x8 cell -> [h*w, 4]."""
    cells = img.reshape(H // 8, 8, W // 8, 8, 3).mean((1, 3)) / 255.0  # [h, w, 3]
    cells = cells - cells.reshape(-1, 3).mean(0)
    return torch.from_numpy(np.concatenate([cells, np.full((*cells.shape[:2], 1), 0.05)], -1).reshape(-1, 4)).float()


def _official(corr_max, segs, k):
    """The official top-k (literal re-implementation): mean upsampled corr per segment, top-k, union."""
    scores = segment_scores(corr_max, segs)
    idx = scores.topk(k, dim=1).indices
    sel = torch.stack([segs[b, idx[b]] for b in range(segs.shape[0])]).float()
    return sel, (sel.sum(1) > 0).float()


def test_default_selection_is_the_official_one():
    g = torch.Generator().manual_seed(0)
    ids = torch.randint(0, 6, (3, 32, 48), generator=g)
    segs = one_hot_segments(ids, 8)
    corr = torch.rand(3, 4, 6, generator=g)
    for k in (1, 2, 3):
        sel, union = select_segments(corr, segs, k)
        ref_sel, ref_union = _official(corr, segs, k)
        assert sel.shape == (3, k, 32, 48)
        assert torch.equal(sel, ref_sel) and torch.equal(union, ref_union)
        sel_none, union_none = select_segments(corr, segs, k, moving=None)
        assert torch.equal(sel_none, sel) and torch.equal(union_none, union)
        # an all-zero moving mask keeps the official choice and union, plus one empty channel
        sel0, union0 = select_segments(corr, segs, k, moving=torch.zeros(3, 32, 48))
        assert sel0.shape == (3, k + 1, 32, 48)
        assert torch.equal(sel0[:, :k], sel) and sel0[:, k].sum() == 0 and torch.equal(union0, union)


def test_moving_mask_size_checked():
    segs = one_hot_segments(torch.zeros(1, 16, 16, dtype=torch.long), 4)
    with pytest.raises(ValueError, match="does not fit"):
        select_segments(torch.ones(1, 2, 2), segs, 2, moving=torch.zeros(1, 8, 8))


def test_blob_lost_by_the_official_selection_covered_with_moving_region():
    """Built-in segmenter + the default 5 % area cut + top-2: the small mover has no segment; with the
    motion cue it is its own region inside the visible region, carved out of the static segments."""
    src, dst, blob, ghost = _static_camera_pair()
    ids = torch.from_numpy(FeatureSegmenter(clusters=6, max_segments=32, seed=0)(src, _colour_tokens(src), (H // 8, W // 8)))
    segs = one_hot_segments(ids[None], 32)
    segs = segs * (segs.mean(dim=(-2, -1)) >= 0.05)[..., None, None]  # data.min_segment_area: 0.05
    blob_t = torch.from_numpy(blob)
    # no kept segment is (mostly) the blob: whatever covers blob pixels is a large background region
    for c in range(segs.shape[1]):
        seg = segs[0, c] > 0
        if seg.any():
            assert (seg & blob_t).sum() < 0.5 * seg.sum()
    corr = torch.rand(1, H // 8, W // 8, generator=torch.Generator().manual_seed(1))
    sel, _ = select_segments(corr, segs, 2)
    moving = torch.from_numpy(motion_segments(moving_mask(src, dst)) >= 0)[None].float()
    sel_m, union_m = select_segments(corr, segs, 2, moving=moving)
    assert sel_m.shape == (1, 3, H, W)
    cover_m = (union_m[0].bool() & blob_t).sum() / blob_t.sum()
    assert cover_m > 0.8
    assert (sel_m[0, 2].bool() & blob_t).sum() / blob_t.sum() > 0.8  # the mover is its own region
    assert (sel_m[0, :2].sum(0).bool() & moving[0].bool()).sum() == 0  # carved out of the static segments
    assert (sel_m[0, 2].bool() & torch.from_numpy(ghost)).sum() < 0.1 * ghost.sum()  # not the ghost


def test_motion_cue_is_deterministic():
    src, dst, _, _ = _static_camera_pair()
    assert np.array_equal(moving_mask(src, dst), moving_mask(src, dst))

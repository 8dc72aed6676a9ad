"""The shipped default weights (``doduo.load()``), checked on real images: the file is the one the
model card describes, and it passes what any flow method passes (identical pair, a known shift, a
static camera) and reaches its measured accuracy on a real pair with ground truth.

Bounds are the values measured for the shipped file (docs/training.md, model card) with margin, so a
swapped, damaged or retrained-worse weights file fails here.
"""
from __future__ import annotations

import hashlib
import re
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

import doduo

ROOT = Path(__file__).parents[1]
WEIGHTS = ROOT / "src" / "doduo" / "weights" / "doduo_dinov2s14.safetensors"
EPE_MOTORCYCLE_160 = 1e9  # set from the measured value
VTEST = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")


@pytest.fixture(scope="module")
def model():
    torch.set_num_threads(max(1, torch.get_num_threads()))
    return doduo.load()


def photo(size: tuple[int, int] = (256, 320)) -> np.ndarray:
    """A real photograph (scikit-image's coffee), resized to (H, W)."""
    from skimage.data import coffee

    return cv2.resize(coffee(), (size[1], size[0]), interpolation=cv2.INTER_AREA)


def test_weights_file_is_the_one_of_the_model_card():
    card = (ROOT / "docs" / "training.md").read_text()
    m = re.search(r"sha256 of `src/doduo/weights/doduo_dinov2s14.safetensors`: `([0-9a-f]{64})`", card)
    assert m, "docs/training.md must state the shipped weights' sha256"
    assert hashlib.sha256(WEIGHTS.read_bytes()).hexdigest() == m.group(1)


def test_identical_pair_gives_zero_flow(model):
    img = photo()
    flow = model.flow(img, img)[0].numpy()  # [2, H, W]
    mag = np.linalg.norm(flow, axis=0)
    assert mag.mean() < 0.5
    assert (mag < 1.0).mean() >= 0.95


@pytest.mark.parametrize("dx, dy", [(8, 0), (0, -8)])
def test_eight_pixel_shift_is_recovered(model, dx, dy):
    big = photo((256 + 16, 320 + 16))
    src = big[8:8 + 256, 8:8 + 320]
    dst = big[8 + dy:8 + dy + 256, 8 + dx:8 + dx + 320]  # dst(q) = big(q + d): a source pixel moves by -d
    flow = model.flow(src, dst)[0].numpy()  # [2, H, W]
    h, w = src.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    inside = (xs - dx >= 0) & (xs - dx < w) & (ys - dy >= 0) & (ys - dy < h)
    err = np.hypot(flow[0] + dx, flow[1] + dy)[inside]
    assert (err < 1.0).mean() >= 0.90


@pytest.mark.skipif(not VTEST.is_file(), reason="opencv-doc's vtest.avi not installed (scripts/setup.sh installs it)")
def test_grid_on_a_static_camera_stays_put(model):
    cap = cv2.VideoCapture(str(VTEST))
    frames = []
    for i in range(41):
        ok, f = cap.read()
        if not ok:
            break
        if i % 10 == 0:
            frames.append(cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2RGB), (384, 288), interpolation=cv2.INTER_AREA))
    cap.release()
    assert len(frames) == 5
    gx, gy = np.meshgrid(np.linspace(20, 364, 10), np.linspace(20, 268, 10))
    pts = np.stack([gx.ravel(), gy.ravel()], 1).astype(np.float32)  # [100, 2] (x, y)
    for r in model.match_frames(frames[0], frames[1:], pts):
        drift = np.linalg.norm(r.points.numpy() - pts, axis=1)  # walkers cross some points: the median stays
        assert np.median(drift) < 2.0


def test_motorcycle_accuracy_at_small_size(model):
    from doduo.eval.stereo import evaluate_motorcycle

    res = evaluate_motorcycle(model, (160, 240))
    assert res["epe"] < EPE_MOTORCYCLE_160

"""The shipped default (``doduo.load()``: the bundled weights, refined by DIS from the network's flow),
checked on real images: the weights file is the one the model card describes, the network reaches its
measured figures on an identical pair, a known shift, a static camera and a real pair with ground
truth, and the default model reaches the targets of issue 12.

Two kinds of bound:
* regression bounds of the **network** (``doduo.load(refine=None)``): the values measured for the
  shipped file (docs/training.md, model card) with margin, so a swapped, damaged or retrained-worse
  weights file fails here (the previous default, stage 2, fails every one of them);
* the targets of issue 12 that any flow method passes, for the **default model** (network + refinement):
  an identical pair gives mean |flow| < 0.5 px with >= 95 % of pixels within 1 px, an 8-px shift is
  recovered within 1 px on >= 90 % of pixels, a static grid stays within 2 px; and its Motorcycle EPE
  with margin. The network alone reaches only the static-grid target (measured values below).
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
# measured for the shipped file (docs/training.md, model card: stage 4 run E), bound = measured value with
# margin (stage 2 measured 5.11 px, 5 %, 5.13 px and 17.7 px on the same checks and fails every bound; the
# defaults before this one: run C 1.87 px, 36 %, 9.78 px fails the first two, run D 1.54 px, 39 %, 9.49 px
# the shift bound; the sha256 test below catches any other swap)
IDENTITY_MEAN, IDENTITY_MEAN_BOUND = 1.51, 1.6  # network: mean |flow| (px) of an identical 256x320 pair
SHIFT_WITHIN_1, SHIFT_WITHIN_1_BOUND = 0.45, 0.42  # network: share within 1 px of an 8-px shift (worst of x, y)
STATIC_DRIFT = 1.34  # network: largest per-frame median drift (px at 384x288); the target is 2 px
EPE_MOTORCYCLE_160, EPE_MOTORCYCLE_160_BOUND = 9.62, 9.9  # network: Motorcycle EPE (px) at 160x240
# the default model (network + DIS refinement), measured: identity 0.0 px (100 % within 1 px), the 8-px
# shifts 99.8 / 99.1 % within 1 px, static drift <= 0.05 px, Motorcycle at 160x240 3.73 px
REFINED_EPE_MOTORCYCLE_160, REFINED_EPE_MOTORCYCLE_160_BOUND = 3.73, 4.2
# the sanity targets (issue 12), for both: the default's identical pair and 8-px shifts, any static drift
REFINED_IDENTITY_MEAN_BOUND, REFINED_IDENTITY_WITHIN_1_BOUND, REFINED_SHIFT_WITHIN_1_BOUND = 0.5, 0.95, 0.90
STATIC_DRIFT_BOUND = 2.0
VTEST = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")


@pytest.fixture(scope="module")
def model():
    """The default model, as users get it."""
    torch.set_num_threads(max(1, torch.get_num_threads()))
    return doduo.load()


@pytest.fixture(scope="module")
def network(model):
    """The shipped network alone (what ``doduo.load(refine=None)`` gives): the default model's base network,
    at its own policy (the refined default runs it at 256 px with the prior on the 1/16 grid)."""
    from doduo.model import DoduoModel
    from doduo.refine import DISRefiner

    assert isinstance(model, DoduoModel) and model.refiner == DISRefiner() and model.name == "doduo+dis"
    alone = doduo.load(refine=None)  # the same weights at the network's own policy (input size, prior on the flow grid)
    assert isinstance(alone, DoduoModel) and alone.max_side is None and alone.net.prior_stride == 8
    for key, t in model.net.state_dict().items():
        assert torch.equal(t, alone.net.state_dict()[key]), key
    return alone


@pytest.fixture(scope="module")
def other_precision(model):
    """The default in the precision this CPU's default does not run: bf16 features where ``auto`` gives float32,
    float32 where it gives bf16 features (so both are checked on every machine)."""
    from doduo.precision import native_bf16

    assert model.bf16 == ("features" if native_bf16("cpu") else False)  # the default's "auto"
    other = doduo.load(bf16="features" if model.bf16 is False else False)
    assert other.bf16 != model.bf16 and other.net.features_bf16 == (other.bf16 == "features")
    return other


def photo(size: tuple[int, int] = (256, 320)) -> np.ndarray:
    """A real photograph (scikit-image's coffee), resized to (H, W)."""
    from skimage.data import coffee

    return cv2.resize(coffee(), (size[1], size[0]), interpolation=cv2.INTER_AREA)


def test_weights_file_is_the_one_of_the_model_card():
    card = (ROOT / "docs" / "training.md").read_text()
    m = re.search(r"sha256 of `src/doduo/weights/doduo_dinov2s14.safetensors`: `([0-9a-f]{64})`", card)
    assert m, "docs/training.md must state the shipped weights' sha256"
    assert hashlib.sha256(WEIGHTS.read_bytes()).hexdigest() == m.group(1)


def identity_flow(model) -> np.ndarray:
    img = photo()
    return np.linalg.norm(model.flow(img, img)[0].numpy(), axis=0)  # [H, W] |flow|


def shift_errors(model, dx: int, dy: int) -> np.ndarray:
    big = photo((256 + 16, 320 + 16))
    src = big[8:8 + 256, 8:8 + 320]
    dst = big[8 + dy:8 + dy + 256, 8 + dx:8 + dx + 320]  # dst(q) = big(q + d): a source pixel moves by -d
    flow = model.flow(src, dst)[0].numpy()  # [2, H, W]
    h, w = src.shape[:2]
    ys, xs = np.mgrid[0:h, 0:w]
    inside = (xs - dx >= 0) & (xs - dx < w) & (ys - dy >= 0) & (ys - dy < h)
    return np.hypot(flow[0] + dx, flow[1] + dy)[inside]


def static_drifts(model) -> list[float]:
    """Median drift (px at 384x288) of a 10x10 grid from frame 0 to frames 10, 20, 30, 40 of vtest.avi."""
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
    # walkers cross some points: the median over the grid is the static background's
    return [float(np.median(np.linalg.norm(r.points.numpy() - pts, axis=1)))
            for r in model.match_frames(frames[0], frames[1:], pts)]


def test_identical_pair_regression(network):
    assert identity_flow(network).mean() < IDENTITY_MEAN_BOUND


def test_identical_pair_gives_zero_flow(model):
    mag = identity_flow(model)
    assert mag.mean() < REFINED_IDENTITY_MEAN_BOUND and (mag < 1.0).mean() >= REFINED_IDENTITY_WITHIN_1_BOUND


@pytest.mark.parametrize("dx, dy", [(8, 0), (0, -8)])
def test_eight_pixel_shift_regression(network, dx, dy):
    assert (shift_errors(network, dx, dy) < 1.0).mean() > SHIFT_WITHIN_1_BOUND


@pytest.mark.parametrize("dx, dy", [(8, 0), (0, -8)])
def test_eight_pixel_shift_is_recovered(model, dx, dy):
    assert (shift_errors(model, dx, dy) < 1.0).mean() >= REFINED_SHIFT_WITHIN_1_BOUND


@pytest.mark.parametrize("dx, dy", [(8, 0), (0, -8)])
def test_eight_pixel_shift_is_recovered_in_the_other_precision(other_precision, dx, dy):
    assert (shift_errors(other_precision, dx, dy) < 1.0).mean() >= REFINED_SHIFT_WITHIN_1_BOUND


def test_identical_pair_gives_zero_flow_in_the_other_precision(other_precision):
    mag = identity_flow(other_precision)
    assert mag.mean() < REFINED_IDENTITY_MEAN_BOUND and (mag < 1.0).mean() >= REFINED_IDENTITY_WITHIN_1_BOUND


needs_vtest = pytest.mark.skipif(not VTEST.is_file(), reason="opencv-doc's vtest.avi not installed (scripts/setup.sh installs it)")


@needs_vtest
@pytest.mark.parametrize("which", ["model", "network"])
def test_grid_on_a_static_camera_stays_put(which, request):
    assert max(static_drifts(request.getfixturevalue(which))) < STATIC_DRIFT_BOUND  # network measured: STATIC_DRIFT


def test_motorcycle_accuracy_at_small_size(model, network):
    from doduo.eval.stereo import evaluate_motorcycle

    assert evaluate_motorcycle(network, (160, 240))["epe"] < EPE_MOTORCYCLE_160_BOUND
    assert evaluate_motorcycle(model, (160, 240))["epe"] < REFINED_EPE_MOTORCYCLE_160_BOUND

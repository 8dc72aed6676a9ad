"""One network pass per pair: `doduo match`'s files, tracking and TAP-Vid's backward check reuse it.

The network's per-image work (``encode_image``) and per-pair work (``match_states``: transformer and
matching) are counted with a wrapper on a tiny Doduo network; the outputs are compared with the
old two-pass paths (``predict`` then ``match``; ``match_frames`` then a backward ``match`` per frame).
"""
from __future__ import annotations

import json

import numpy as np
import pytest
import skimage.data
import torch
from PIL import Image

from fakes import TinyBackbone

from doduo.baselines.opencv_flow import DISFlow
from doduo.conventions import grid_points
from doduo.track.protocol import match_with_backward
from doduo.io import read_flo
from doduo.model import DoduoModel
from doduo.models.doduo_net import DoduoNet
from doduo.pair_outputs import write_pair_outputs
from doduo.results import sample_judgement
from doduo.track import track_points
from doduo.viz import draw_matches


class Counted:
    """Counts images encoded and pairs matched (batch rows) by a wrapped network."""

    def __init__(self, net: DoduoNet):
        self.images = self.pairs = 0
        encode, match = net.encode_image, net.match_states

        def encode_image(x, sem=None):
            self.images += x.shape[0]
            return encode(x, sem)

        def match_states(a, b, upsample=True, bidirectional=False):
            self.pairs += a.feat.shape[0]
            return match(a, b, upsample, bidirectional)

        net.encode_image, net.match_states = encode_image, match_states

    def reset(self) -> None:
        self.images = self.pairs = 0


@pytest.fixture(scope="module")
def tiny():
    torch.manual_seed(0)
    model = DoduoModel(DoduoNet(TinyBackbone(), candidate_ratio=0.25), frame_batch=2)
    return model, Counted(model.net)


def _pair():
    img = skimage.data.astronaut()[::4, ::4][:60, :90]  # 60 x 90: resized to a 64 x 96 working size
    return img, np.roll(img, (2, 3), axis=(0, 1))


def test_write_pair_outputs_runs_the_network_once_and_writes_the_same_files(tiny, tmp_path):
    model, count = tiny
    a, b = _pair()
    count.reset()
    summary = write_pair_outputs(model, a, b, tmp_path, n_points=20)
    assert (count.images, count.pairs) == (2, 1)  # one pass: both images encoded once, one pair matched

    # the old path: predict for the dense files, then match (a second pass) for matches.png
    count.reset()
    res = model.predict(a, b)
    pts = grid_points(*a.shape[:2], 4).astype(np.float32)  # write_pair_outputs' grid for n_points=20: 4 x 4
    old = model.match(a, b, pts)
    assert (count.images, count.pairs) == (4, 2)
    flow = res.flow[0].numpy()
    np.testing.assert_array_equal(np.load(tmp_path / "flow.npy"), flow)
    np.testing.assert_array_equal(read_flo(tmp_path / "flow.flo"), np.moveaxis(flow, 0, -1))
    new = model.match_from(res, pts)
    # predict encodes the two images as one batch, match one at a time: float rounding, amplified by
    # the soft-argmax of random weights (the shipped model gave identical files at 500 x 741)
    np.testing.assert_allclose(new.points.numpy(), old.points.numpy(), atol=1e-3)
    # the confidence: match_from's is the dense pass's at each point's pixel; the sparse path computes the same cues
    # from the 1/8 flow, which the resampling of this 60 x 90 input and the random weights' steep flows spread
    np.testing.assert_array_equal(new.confidence.numpy(), sample_judgement(res, torch.from_numpy(pts))[0].numpy())
    np.testing.assert_allclose(new.confidence.numpy(), old.confidence.numpy(), atol=0.06)
    with Image.open(tmp_path / "matches.png") as im:
        np.testing.assert_array_equal(np.asarray(im), draw_matches(a, b, pts, new.points.numpy(), confidence=new.confidence.numpy()))
    np.testing.assert_array_equal(np.load(tmp_path / "confidence.npy"), res.confidence[0].numpy())
    np.testing.assert_array_equal(np.load(tmp_path / "visible.npy"), res.visible[0].numpy())
    c = summary["confidence"]
    assert c["mean"] == pytest.approx(float(res.confidence.mean()), abs=1e-6) and c["tolerance_px"] == res.tolerance_px
    assert c["share_at_least_0.9"] == pytest.approx(float((res.confidence >= 0.9).float().mean()), abs=1e-6)
    assert c["quantiles"]["p50"] == pytest.approx(float(res.confidence.median()), abs=1e-3)
    assert json.loads((tmp_path / "summary.json").read_text()) == summary


def test_match_from_equals_match_for_dense_models():
    a, b = _pair()
    model, pts = DISFlow(), grid_points(*a.shape[:2], 5)
    old, new = model.match(a, b, pts), model.match_from(model.predict(a, b), pts)
    np.testing.assert_array_equal(new.points.numpy(), old.points.numpy())
    np.testing.assert_array_equal(new.confidence.numpy(), old.confidence.numpy())


def _old_match_with_backward(model, query, frames, pts):
    """The previous two-pass protocol: forward match_frames, then match(frame, query, prediction) per frame."""
    out = []
    for res, frame in zip(model.match_frames(query, frames, pts), frames):
        pred = res.points.numpy().astype(np.float64)
        back = model.match(frame, query, pred.astype(np.float32)).points.numpy()
        out.append((pred, res.confidence.numpy(), np.linalg.norm(back - pts, axis=-1)))
    return out


@pytest.mark.parametrize("frame_batch", [1, 2])
def test_backward_check_comes_from_the_same_pass(tiny, frame_batch):
    model, count = tiny
    query, _ = _pair()
    frames = [np.roll(query, (k, 2 * k), axis=(0, 1)) for k in range(1, 6)]
    pts = np.array([[10, 12], [40.5, 33], [80, 50], [0, 0]], np.float32)
    model.frame_batch = frame_batch
    try:
        count.reset()
        new = list(match_with_backward(model, query, frames, pts))
        assert (count.images, count.pairs) == (1 + 5, 5)  # each frame encoded once, one pass per pair
        count.reset()
        old = _old_match_with_backward(model, query, frames, pts)
        assert (count.images, count.pairs) == (1 + 5 + 2 * 5, 2 * 5)
    finally:
        model.frame_batch = 2
    for n, (p, c, e) in zip(new, old):
        if frame_batch == 1:  # same batches as the old backward match: identical
            np.testing.assert_array_equal(n.points, p)
            np.testing.assert_array_equal(n.fb_error, e)
        else:  # frames encoded in batches of 2 (the old backward encoded one at a time): float rounding
            np.testing.assert_array_equal(n.points, p)
            np.testing.assert_allclose(n.fb_error, e, atol=1e-3)
        np.testing.assert_array_equal(n.confidence, c)


def test_track_points_runs_each_pair_once(tiny):
    model, count = tiny
    query, _ = _pair()
    video = np.stack([np.roll(query, (k, k), axis=(0, 1)) for k in range(4)])  # [4, 60, 90, 3]
    q = np.array([[0, 20.0, 30.0], [2, 50.0, 25.0], [2, 10.0, 10.0]])
    count.reset()
    res = track_points(model, video, q)
    assert res.tracks.shape == (4, 3, 2)
    assert count.pairs == 2 * 3  # two query frames, each against the 3 other frames
    assert count.images == 2 + 2 * 3

"""The viewer's cached answers equal the library's: match(), flow(), the candidate mask, and the static payload."""
from __future__ import annotations

import json
import re

import numpy as np
import pytest
import torch

import doduo
from doduo.viewer import build_session, inspect_pair, render_static
from doduo.viewer.layers import fb_error_map
from doduo.viewer.payload import pack, pack_candidates, unpack
from fakes import tiny_model
from test_viewer_support import image_pair


@pytest.fixture(scope="module")
def model():
    return tiny_model()


@pytest.fixture(scope="module")
def pair():
    return image_pair()  # 250 x 240: the network runs at 256 x 240 (resolution policy)


@pytest.fixture(scope="module")
def session(model, pair):
    return build_session(model, *pair)


def _points(h, w, n=40, seed=0):
    g = np.random.default_rng(seed)
    p = np.stack([g.uniform(-0.5, w - 0.5, n), g.uniform(-0.5, h - 0.5, n)], 1)
    corners = np.array([[-0.5, -0.5], [w - 0.5, h - 0.5], [0, h - 1], [w - 1, 0], [w / 2, h / 2]])
    return np.concatenate([p, corners]).astype(np.float32)


def test_cached_answers_equal_match_after_resizing(model, pair, session):
    h, w = pair[0].shape[:2]
    assert session.inspection.working_size == (256, 240)
    assert session.inspection.stride == pytest.approx((8.0, 8 * 250 / 256))
    p = _points(h, w)
    ref = model.match(*pair, p)
    got = session.query.answer(p)
    np.testing.assert_allclose(got.target, ref.points.numpy(), atol=1e-3, rtol=0)
    # the confidence of predict (the dense pass the viewer caches) at each point's pixel, as match_from gives it
    np.testing.assert_allclose(got.confidence, model.match_from(model.predict(*pair), p).confidence.numpy(), atol=1e-6, rtol=0)


def test_max_side_policy_is_followed(pair):
    model = tiny_model()
    model.max_side = 128  # the resolution policy of flow(): downscale so that the longer side fits
    s = build_session(model, *pair)
    assert s.inspection.working_size == (128, 128) and s.inspection.grid == (16, 16)
    p = _points(*pair[0].shape[:2], n=15, seed=2)
    np.testing.assert_allclose(s.query.answer(p).target, model.match(*pair, p).points.numpy(), atol=1e-3, rtol=0)
    np.testing.assert_allclose(s.inspection.flow, model.flow(*pair)[0].numpy(), atol=1e-4, rtol=0)


def test_forward_backward_error_is_the_round_trip_of_match(model, pair, session):
    p = _points(*pair[0].shape[:2], n=20, seed=1)
    fwd = model.match(pair[0], pair[1], p).points
    back = model.match(pair[1], pair[0], fwd.numpy()).points
    got = session.query.answer(p)
    np.testing.assert_allclose(got.fb_error, (back - torch.from_numpy(p)).norm(dim=1).numpy(), atol=2e-3, rtol=0)


def test_cached_flow_equals_flow(model, pair, session):
    np.testing.assert_allclose(session.inspection.flow, model.flow(*pair)[0].numpy(), atol=1e-4, rtol=0)


def test_candidate_sets_equal_the_dense_mask_and_explain_the_flow(model, pair, session):
    insp = session.inspection
    res = model.predict(*pair, with_mask=True)
    mask = res.candidate_mask[0].numpy()  # [N, N] True = excluded
    h, w = insp.grid
    cols, rows = np.arange(h * w) % w, np.arange(h * w) // w
    for n in range(0, h * w, 37):
        cells, prob = insp.candidates.of(n)
        assert set(cells.tolist()) == set(np.flatnonzero(~mask[n]).tolist())
        assert prob.sum() == pytest.approx(1.0, abs=1e-5)
        # the flow of the cell is the soft-argmax over exactly these candidates (grid cells x stride)
        pos = np.stack([(prob * cols[cells]).sum(), (prob * rows[cells]).sum()])
        expect = (pos - [cols[n], rows[n]]) * insp.stride
        np.testing.assert_allclose(insp.grid_fwd[:, rows[n], cols[n]], expect, atol=1e-3, rtol=0)


def test_point_json_candidates_are_those_of_the_nearest_cell(session):
    insp = session.inspection
    sx, sy = insp.stride
    j = session.query.point_json(5 * sx + 1.0, 3 * sy + 0.5)  # inside cell (5, 3)
    assert j["cell"] == [5, 3]
    cells, prob = insp.candidates.of(3 * insp.grid[1] + 5)
    assert j["candidates"]["cells"] == cells.tolist()
    np.testing.assert_allclose(j["candidates"]["prob"], prob, atol=1e-6)


def test_generic_model_uses_its_dense_flow():
    src, dst = image_pair(64, 48)
    zero = doduo.load("zero")
    insp = inspect_pair(zero, src, dst)
    assert insp.candidates is None and insp.stride == (1.0, 1.0)
    s = build_session(zero, src, dst)
    p = _points(64, 48, n=10)
    a = s.query.answer(p)
    np.testing.assert_array_equal(a.target, p)
    np.testing.assert_array_equal(a.confidence, zero.match_from(zero.predict(src, dst), p).confidence.numpy())
    np.testing.assert_array_equal(a.fb_error, 0.0)
    assert s.query.point_json(3, 4)["candidates"] is None


def test_out_of_range_points_are_rejected(session):
    h, w = session.inspection.size
    for bad in ([[-0.6, 0]], [[0, h - 0.4]], [[w, 0]], [[np.nan, 1]], [[1, 2, 3]]):
        with pytest.raises(ValueError):
            session.query.answer(np.array(bad, dtype=np.float64))


def test_overlays_warp_target_onto_source(session):
    src, dst = image_pair(256, 256)
    s = build_session(tiny_model(), src, dst)
    interior = (slice(40, 216), slice(40, 216))
    err_warped = np.abs(s.layers.warped[interior].astype(float) - src[interior]).mean()
    err_raw = np.abs(dst[interior].astype(float) - src[interior]).mean()
    assert err_warped < 0.5 * err_raw, (err_warped, err_raw)
    assert s.layers.flow.shape == s.layers.fb.shape == s.layers.confidence.shape == src.shape


def test_fb_error_map_values():
    f = np.zeros((2, 20, 30), np.float32)
    f[0] = 3.0  # everything moves right by 3
    b = np.zeros_like(f)
    b[0] = -3.0  # and back
    np.testing.assert_allclose(fb_error_map(f, b), 0.0, atol=1e-6)
    b[1] = 4.0  # backward also moves down 4: error 4
    np.testing.assert_allclose(fb_error_map(f, b), 4.0, atol=1e-6)


def test_payload_round_trip_and_quantisation(session):
    a = np.arange(12, dtype=np.float32).reshape(3, 4) / 7
    np.testing.assert_array_equal(unpack(pack(a, "float32")), a)
    c = session.inspection.candidates
    n = session.inspection.grid[0] * session.inspection.grid[1]
    d = pack_candidates(c, n)
    counts, cells = unpack(d["counts"]), unpack(d["cells"])
    np.testing.assert_array_equal(counts, np.diff(c.offsets))
    np.testing.assert_array_equal(cells, c.cells)
    row_max = np.repeat(unpack(d["row_max"]), counts)
    deq = unpack(d["prob_q"]) / 255 * row_max
    assert np.all(np.abs(deq - c.prob) <= row_max / 510 + 1e-7)


def test_static_page_is_self_contained(session):
    html = render_static(session)
    assert not re.search(r"""(src|href)\s*=\s*["'](https?:)?//""", html), "the page must not load anything remote"
    assert 'src="static/' not in html and 'href="static/' not in html
    blob = re.search(r'<script type="application/json" id="doduo-data">(.*?)</script>', html, re.S).group(1)
    data = json.loads(blob)
    assert data["meta"]["size"] == [250, 240] and data["meta"]["grid"] == [32, 30]
    assert data["meta"]["images"]["src"].startswith("data:image/jpeg;base64,")
    np.testing.assert_array_equal(unpack(data["arrays"]["grid_fwd"]), session.inspection.grid_fwd)
    assert len(html) < 900_000  # compact: images, four overlays, the dense float32 confidence and 960 cells' candidate sets


def test_full_doduo_network_in_the_official_layout(official_ckpt):
    """The real Doduo network (CNN + transformer + DINO prior, recipe weights) through the same path."""
    model = doduo.load(str(official_ckpt))
    pair = image_pair(90, 120)  # working size 96 x 128: at 1 % every cell keeps >= 2 candidates (docs/inputs.md)
    s = build_session(model, *pair)
    assert s.inspection.grid == (12, 16) and s.inspection.candidates is not None
    p = _points(90, 120, n=12, seed=3)
    ref = model.match(*pair, p)
    a = s.query.answer(p)
    np.testing.assert_allclose(a.target, ref.points.numpy(), atol=1e-3, rtol=0)
    np.testing.assert_allclose(a.confidence, model.match_from(model.predict(*pair), p).confidence.numpy(), atol=1e-5, rtol=0)
    mask = model.predict(*pair, with_mask=True).candidate_mask[0].numpy()
    for n in range(12 * 16):
        assert set(s.inspection.candidates.of(n)[0].tolist()) == set(np.flatnonzero(~mask[n]).tolist())

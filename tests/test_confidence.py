"""The confidence of a returned flow (doduo.confidence): cues, calibration, and what models return."""
from __future__ import annotations

import numpy as np
import pytest
import torch

import doduo
from doduo.confidence import (CUES, _box_mean, GENERIC_CUES, Calibration, dense_cues, normalised_grey, pixel_cues, point_cues,
                              shipped_calibration)
from doduo.conventions import coords_grid, sample


def _smooth_image(h: int = 48, w: int = 64, seed: int = 0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.rand(1, 3, h // 4, w // 4, generator=g)
    return torch.nn.functional.interpolate(x, size=(h, w), mode="bilinear", align_corners=False)  # [1, 3, H, W]


def test_dense_cues_equal_point_cues_at_pixel_centres():
    a, b = _smooth_image(seed=1), _smooth_image(seed=2)
    g = torch.Generator().manual_seed(3)
    flow, back = torch.randn(1, 2, 48, 64, generator=g) * 5, torch.randn(1, 2, 48, 64, generator=g) * 5
    peak, cells = torch.rand(1, 6, 8, generator=g), torch.randn(1, 2, 6, 8, generator=g) * 4
    ga, gb = normalised_grey(a), normalised_grey(b)
    dense = dense_cues(ga, gb, flow, back, peak, cells, (8.0, 8.0))
    assert set(dense) == set(CUES) and all(v.shape == (1, 48, 64) for v in dense.values())
    p = coords_grid(1, 48, 64).flatten(2).transpose(1, 2)  # [1, HW, 2]
    f = flow.flatten(2).transpose(1, 2)
    rt = f + sample(back, p + f, padding="border")
    q = (p + 0.5) / 8 - 0.5
    pk = sample(peak[:, None], q, mode="nearest", padding="border")[..., 0]
    net = sample(cells, q, padding="border")
    sparse = point_cues(ga, gb, p, f, rt, pk, net)
    for k in CUES:
        torch.testing.assert_close(dense[k].reshape(1, -1), sparse[k], atol=1e-5, rtol=0, msg=k)


def test_pixel_cues_equal_dense_cues_at_those_pixels():
    a, b = _smooth_image(seed=5), _smooth_image(seed=6)
    g = torch.Generator().manual_seed(2)
    flow, back = torch.randn(2, 1, 2, 48, 64, generator=g) * 4
    peak, cells = torch.rand(1, 6, 8, generator=g), torch.randn(1, 2, 6, 8, generator=g) * 4
    ga, gb = normalised_grey(a), normalised_grey(b)
    dense = dense_cues(ga, gb, flow, back, peak, cells, (8.0, 8.0))
    px = torch.tensor([[[0.0, 0.0], [63.0, 47.0], [17.0, 30.0], [40.0, 5.0]]])  # [1, 4, 2] pixel centres
    at = pixel_cues(ga, gb, flow, back, px, peak, cells, (8.0, 8.0))
    assert set(at) == set(dense) == set(CUES)
    for k, v in dense.items():
        torch.testing.assert_close(at[k][0], v[0, px[0, :, 1].long(), px[0, :, 0].long()], atol=1e-5, rtol=0)


def test_normalised_grey_is_the_windowed_mean_and_spread():
    """The separable window equals a 2-D 7x7 mean cut at the border (the definition)."""
    a = _smooth_image(seed=7) * 0.5 + torch.rand(1, 3, 48, 64, generator=torch.Generator().manual_seed(3)) * 0.5
    g = a.mean(1, keepdim=True)
    mean = torch.nn.functional.avg_pool2d(g, 7, 1, 3, count_include_pad=False)
    spread = (torch.nn.functional.avg_pool2d(g * g, 7, 1, 3, count_include_pad=False) - mean ** 2).clamp_min(0).sqrt()
    grey = normalised_grey(a)
    torch.testing.assert_close(grey.spread, spread, atol=1e-5, rtol=0)
    torch.testing.assert_close(grey.levels, ((g - mean) / (spread + 0.02)).clamp(-3, 3), atol=1e-3, rtol=0)
    both = torch.cat([g, g * g], 1)  # OpenCV's box filter on the CPU, torch's pooling elsewhere (here: float64)
    torch.testing.assert_close(_box_mean(both.double()).float(), _box_mean(both), atol=1e-6, rtol=0)
    torch.testing.assert_close(_box_mean(both), torch.nn.functional.avg_pool2d(both, 7, 1, 3, count_include_pad=False),
                               atol=1e-6, rtol=0)


def test_cues_measure_what_they_name():
    a = _smooth_image(seed=4)
    b = torch.roll(a, shifts=3, dims=-1)  # b(x + 3) = a(x)
    ga, gb = normalised_grey(a), normalised_grey(b)
    right = torch.zeros(1, 2, 48, 64)
    right[:, 0] = 3.0
    cues = dense_cues(ga, gb, right, -right)
    inner = (slice(None), slice(4, -4), slice(4, -8))
    assert float(cues["fb"][inner].abs().max()) < 1e-5  # a consistent pair of flows: no round-trip error
    assert float(cues["photo"][inner].max()) < 1e-4  # the right flow: the grey levels agree
    assert torch.allclose(cues["magnitude"], torch.full_like(cues["magnitude"], float(np.log1p(3.0))))
    assert not cues["outside"][..., :-4].any() and cues["outside"][..., -1].all()  # the last columns leave the image
    wrong = dense_cues(ga, gb, right * 0, -right)  # zero flow on a shifted pair, a backward flow that disagrees
    assert float(wrong["photo"][inner].mean()) > 0.3
    torch.testing.assert_close(wrong["fb"], torch.full_like(wrong["fb"], float(np.log1p(3.0))))


def test_calibration_round_trip_and_checks(tmp_path):
    cal = Calibration(cues=("fb", "outside"), weights=(-2.0, -4.0), bias=1.0, visible_weights=(-1.0, -5.0),
                      visible_bias=2.0, fitted_on="test")
    cal.save(tmp_path / "c.json")
    again = Calibration.from_json((tmp_path / "c.json").read_text())
    assert again == cal
    cues = {"fb": torch.tensor([0.0, 2.0]), "outside": torch.tensor([0.0, 0.0])}
    torch.testing.assert_close(cal.confidence(cues), torch.sigmoid(torch.tensor([1.0, -3.0])))
    with pytest.raises(ValueError, match="cues"):
        Calibration(cues=("nonsense",), weights=(1.0,), bias=0.0, visible_weights=(1.0,), visible_bias=0.0)
    with pytest.raises(ValueError, match="does not give"):
        Calibration(cues=("fb", "peak"), weights=(1.0, 1.0), bias=0.0, visible_weights=(1.0, 1.0),
                    visible_bias=0.0).confidence({"fb": torch.zeros(2)})


def test_shipped_calibrations_were_fitted_on_the_selection_set():
    for name, cues in (("doduo+dis", CUES), ("doduo", tuple(c for c in CUES if c != "step")), ("generic", GENERIC_CUES)):
        cal = shipped_calibration(name)
        assert cal is not None and cal.cues == cues and "selection" in cal.fitted_on, name
        fb = cal.weights[cal.cues.index("fb")]
        outside = cal.weights[cal.cues.index("outside")]
        # a larger round trip, a target out of view: less confidence (the network alone's soft-argmax never
        # leaves the image, so its weight for it is 0)
        assert fb < 0 and outside <= 0, name
    assert doduo.load().calibration == shipped_calibration("doduo+dis")
    assert doduo.load("dis").calibration is None and doduo.load("dis").confidence_calibration == shipped_calibration("generic")


def _occluded_pair() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A real photo shifted by (6, 4) px, with a square pasted into the target: (src, dst, occluded [H, W])."""
    from skimage.data import stereo_motorcycle

    left, right, _ = stereo_motorcycle()
    src = np.ascontiguousarray(left[100:292, 200:456])  # [192, 256, 3]
    dst = np.roll(src, (4, 6), axis=(0, 1)).copy()
    patch = right[:64, :64]
    dst[60:124, 100:164] = patch  # an occluder
    occluded = np.zeros(src.shape[:2], bool)
    occluded[56:120, 94:158] = True  # source pixels whose target is covered
    return src, dst, occluded


def test_default_confidence_separates_right_from_occluded():
    src, dst, occluded = _occluded_pair()
    model = doduo.load()
    res = model.predict(src, dst)
    assert res.confidence.shape == (1, 192, 256) and res.visible.shape == (1, 192, 256) and res.visible.dtype == torch.bool
    assert res.tolerance_px == model.confidence_calibration.tolerance_px
    conf = res.confidence[0].numpy()
    err = np.linalg.norm(res.flow[0].permute(1, 2, 0).numpy() - np.array([6.0, 4.0]), axis=-1)
    inner = np.zeros_like(occluded)
    inner[16:-16, 16:-16] = True
    right = inner & ~occluded & (err < 1)
    assert right.mean() > 0.5
    assert np.median(conf[right]) > 0.6 and np.median(conf[occluded]) < 0.3  # confident where right, not where hidden
    vis = res.visible[0].numpy()
    # the visibility call is the weaker half (it finds about half the occluded pixels of the selection set,
    # docs/confidence.md): here it keeps the right pixels and drops a share of the hidden ones
    assert vis[right].mean() > 0.95 and vis[occluded].mean() < vis[right].mean() - 0.1
    m = model.match(src, dst, [[128.0, 40.0], [126.0, 88.0]])  # an open point, an occluded one
    assert m.visible.tolist() == [bool(res.visible[0, 40, 128]), bool(res.visible[0, 88, 126])]
    torch.testing.assert_close(m.confidence, res.confidence[0, [40, 88], [128, 126]], atol=1e-6, rtol=0)


@pytest.mark.parametrize("name, kw", [("doduo", {"refine": None}), ("dis", {})])
def test_other_models_confidence_matches_predict(name, kw):
    src, dst, occluded = _occluded_pair()
    model = doduo.load(name, **kw)
    res = model.predict(src, dst)
    assert model.predict(src, dst, with_confidence=False).confidence is None
    torch.testing.assert_close(model.flow(src, dst), res.flow)
    pts = np.array([[20.0, 30.0], [128.0, 40.0], [126.0, 88.0], [250.0, 180.0]], np.float32)
    m = model.match(src, dst, pts)  # Doduo's sparse path computes its cues at the points: the same values
    x, y = pts[:, 0].astype(int), pts[:, 1].astype(int)
    torch.testing.assert_close(m.confidence, res.confidence[0, y, x], atol=2e-3, rtol=0)
    assert np.median(res.confidence[0].numpy()[occluded]) < 0.5

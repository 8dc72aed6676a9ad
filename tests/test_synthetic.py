"""Synthetic motion with exact flow: flows reproduce the source, masks mark out-of-view and occluded
pixels, the 1/8 truth is exact, the supervised loss, the batch mixture and the rank shards."""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from doduo.conventions import warp
from doduo.train.config import DataConfig, SyntheticConfig, load_config
from doduo.train.losses import flow_loss
from doduo.train.media import PhotoCollection
from doduo.train.synthetic import MotionRanges, flow_at_cells, render_pair
from doduo.train.synthetic_data import MixedDataset, SyntheticDataset, motion_ranges, pair_to_item, validation_pairs

STILL = MotionRanges(photometric=False)


def texture(seed: int, h: int = 240, w: int = 320) -> np.ndarray:
    """A smooth random colour texture (made here: no shipped photo is used)."""
    rng = np.random.default_rng(seed)
    tex = (rng.random((h // 4, w // 4, 3)) * 255).astype(np.uint8)
    return cv2.GaussianBlur(cv2.resize(tex, (w, h), interpolation=cv2.INTER_CUBIC), (0, 0), 2.0)


def warped_error(pair, offset: float = 0.0) -> np.ndarray:
    """|target warped back by the flow (+ offset px) - source| per pixel (0..255), ``[H, W]``."""
    src = torch.from_numpy(pair.src).permute(2, 0, 1)[None].float()
    dst = torch.from_numpy(pair.dst).permute(2, 0, 1)[None].float()
    flow = torch.from_numpy(pair.flow).permute(2, 0, 1)[None] + offset
    return (warp(dst, flow) - src).abs().mean(1)[0].numpy()


@pytest.mark.parametrize("seed", range(4))
def test_flow_is_exact_where_valid(seed):
    rng = np.random.default_rng(seed)
    pair = render_pair(rng, texture(seed), [texture(100 + seed), texture(200 + seed)], (96, 128), STILL)
    err = warped_error(pair)
    assert pair.valid.mean() > 0.3
    assert np.median(err[pair.valid]) < 1.5 and err[pair.valid].mean() < 3.0  # bilinear interpolation error only
    assert err[pair.valid].mean() < 0.3 * warped_error(pair, offset=1.5)[pair.valid].mean()  # 1.5 px off is far worse
    assert err[~pair.valid].mean() > 5 * err[pair.valid].mean()


def test_the_wide_motion_of_the_rotation_config_renders_exact_flow():
    """configs/default_rotation.yaml (issue 23): the frame turned up to 90 degrees, layers up to 180, zoom x0.5-2."""
    configs = Path(__file__).parents[1] / "configs"
    cfg, base = load_config(configs / "default_rotation.yaml"), load_config(configs / "default_mixed_e.yaml")
    wide = motion_ranges(cfg.synthetic)
    assert (wide.max_rotation, wide.layer_rotation, wide.scale, wide.perspective) == (90.0, 180.0, (0.5, 2.0), 0.1)
    assert motion_ranges(base.synthetic) == MotionRanges()  # the configs before it: the renderer's old ranges
    assert cfg.model.init == base.model.init and cfg.synthetic.ratio == base.synthetic.ratio
    turned = []
    for seed in range(6):
        rng = np.random.default_rng(seed)
        pair = render_pair(rng, texture(seed), [texture(100 + seed)], (96, 128), replace(wide, photometric=False))
        err, off = warped_error(pair)[pair.valid], warped_error(pair, offset=1.5)[pair.valid]
        assert np.median(err) < 3.0 and err.mean() < 0.2 * off.mean()  # exact up to interpolation (a zoom blurs)
        d = pair.flow[48, 64] - pair.flow[48, 32]  # two pixels 32 apart on a row: their flows differ by the turn
        turned.append(abs(np.degrees(np.arctan2(d[1], 32.0 + d[0]))))
    assert max(turned) > 20  # some turn far beyond the old 12 degrees
    for bad in (["synthetic.scale=[2.0,0.5]"], ["synthetic.max_rotation=200"]):
        with pytest.raises(ValueError, match="synthetic"):
            load_config(None, bad)


def test_out_of_view_mask_matches_the_flow():
    rng = np.random.default_rng(3)
    pair = render_pair(rng, texture(1), [], (96, 128), replace(STILL, max_shift=0.4, nonrigid=0.0))
    h, w = pair.valid.shape
    ys, xs = np.mgrid[0:h, 0:w]
    tx, ty = xs + pair.flow[..., 0], ys + pair.flow[..., 1]
    outside = (tx < -0.5) | (tx > w - 0.5) | (ty < -0.5) | (ty > h - 0.5)
    assert outside.any() and (~outside).any()
    assert np.array_equal(pair.in_view, ~outside)
    assert not pair.occluded.any()  # no layers, nothing covers anything
    assert not (pair.valid & outside).any()


def test_occluded_pixels_are_covered_in_the_target():
    found = False
    for seed in range(20):
        rng = np.random.default_rng(seed)
        pair = render_pair(rng, texture(seed), [texture(50 + seed)] * 3, (96, 128), replace(STILL, max_layers=3))
        occ = pair.occluded
        if occ.sum() < 50:
            continue
        found = True
        err = warped_error(pair)
        assert not (pair.valid & occ).any()
        assert err[occ].mean() > 4 * err[pair.valid].mean()  # the target shows another surface there
    assert found, "no pair with occlusions in 20 seeds"


def test_cell_truth_of_a_translation_is_exact():
    h, w = 64, 96
    flow = np.zeros((h, w, 2), np.float32)
    flow[..., 0], flow[..., 1] = 12.0, -4.0
    valid = np.ones((h, w), bool)
    valid[:8, :8] = False
    cells, ok = flow_at_cells(flow, valid)
    assert cells.shape == (8, 12, 2) and not ok[0, 0] and ok[1:].all()
    assert np.allclose(cells[ok], [1.5, -0.5])


def test_flow_loss_zero_at_truth_grows_with_error_ignores_invalid():
    gt = torch.randn(2, 2, 32, 32) * 5
    valid = torch.ones(2, 32, 32, dtype=torch.bool)
    cells = gt[:, :, 3::8, 3::8] / 8
    vc = torch.ones(2, 4, 4, dtype=torch.bool)
    zero = flow_loss(gt, cells, gt, valid, cells, vc)
    one = flow_loss(gt + 1.0, cells, gt, valid, cells, vc)
    three = flow_loss(gt + 3.0, cells, gt, valid, cells, vc)
    assert zero.shape == (2,) and float(zero.max()) < 1e-2
    assert (one > zero).all() and (three > one).all()
    bad = gt.clone()
    bad[:, :, :16] += 100.0
    half = valid.clone()
    half[:, :16] = False
    assert torch.allclose(flow_loss(bad, cells, gt, half, cells, vc), zero, atol=1e-5)


@pytest.fixture(scope="module")
def photos(tmp_path_factory) -> PhotoCollection:
    root = tmp_path_factory.mktemp("photos")
    for i in range(12):
        img = texture(i, 360, 480)
        if i == 9:  # the held-out photo of split(10): red only, so its use is recognisable
            img[..., :2] = 0  # (BGR: blue and green off)
        cv2.imwrite(str(root / f"p{i:02d}.png"), img)
    (root / "broken.jpg").write_bytes(b"not an image")
    return PhotoCollection([str(root)])


def test_photo_collection_split_and_decoding(photos):
    assert len(photos) == 12  # the unreadable file is skipped
    train, held = photos.split(10)
    assert held == [9] and len(train) == 11 and not set(train) & set(held)
    assert photos.read(0).shape == (360, 480, 3)


def test_colour_variants_of_a_design_are_held_out_together(tmp_path):
    names = ["a.png", "b-d.png", "b-l.png", "c.png", "d/images/64x64.png", "d/images_dark/64x64.png",
             "e-Dark.png", "e-Light.png", "f.png", "g.png"]
    for k, name in enumerate(names):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        cv2.imwrite(str(tmp_path / name), texture(k, 64, 64))
    photos = PhotoCollection([str(tmp_path)], min_side=32)
    assert len(photos) == 10 and len(set(photos.designs)) == 7  # variants stay separate pictures
    for every in (2, 3):
        train, held = photos.split(every)
        assert sorted(train + held) == list(range(10))
        trained = {photos.designs[i] for i in train}
        assert held and not trained & {photos.designs[i] for i in held}


def test_one_layer_per_given_image():
    """The caller draws the layer count: every given image becomes a layer (none: nothing occludes)."""
    for seed in range(8):
        bare = render_pair(np.random.default_rng(seed), texture(seed), [], (96, 128), STILL)
        assert not bare.occluded.any()
        layered = render_pair(np.random.default_rng(seed), texture(seed), [texture(60 + k) for k in range(3)],
                              (96, 128), replace(STILL, max_layers=3))
        assert layered.occluded.sum() > 20, f"seed {seed}: 3 layers given, none occludes"


def test_synthetic_dataset_deterministic_and_shaped(photos):
    cfg = SyntheticConfig(photo_dirs=["unused"], photometric=True)
    ds = SyntheticDataset(photos, photos.split(10)[0], [], cfg, (64, 96), seed=5)
    a, b = ds[17], ds[17]
    assert torch.equal(a["src"], b["src"]) and torch.equal(a["flow"], b["flow"])
    assert a["src"].shape == (3, 64, 96) and a["flow"].shape == (2, 64, 96)
    assert a["flow_cells"].shape == (2, 8, 12) and a["valid_cells"].shape == (8, 12)
    assert not torch.equal(ds[18]["flow"], a["flow"])


def test_ordinary_motion_share_draws_the_default_ranges(photos, monkeypatch):
    """``synthetic.ordinary_motion``: that share of pairs keeps the wide config's shift, layers and deformation
    but the default rotation, zoom and perspective (at 0, every earlier config, all pairs are wide)."""
    import doduo.train.synthetic_data as sd

    seen = []
    monkeypatch.setattr(sd, "render_pair", lambda rng, bg, layers, size, ranges: seen.append((ranges, None)))
    wide = dict(max_rotation=90.0, layer_rotation=180.0, scale=[0.5, 2.0], perspective=0.1, small_motion=0.0)
    for share in (0.0, 0.5):
        seen.clear()
        ds = SyntheticDataset(photos, photos.split(10)[0], [], SyntheticConfig(photo_dirs=["x"], ordinary_motion=share, **wide),
                              (64, 96), seed=5)
        for n in range(200):
            ds.render(n)
        rotations = np.array([r.max_rotation for r, _ in seen])
        assert set(rotations) <= {90.0, 12.0}
        assert all(r.scale == ((0.5, 2.0) if r.max_rotation == 90.0 else MotionRanges.scale) for r, _ in seen)
        assert all(r.max_shift == MotionRanges.max_shift and r.layer_shift == MotionRanges.layer_shift for r, _ in seen)
        if share == 0.0:
            assert (rotations == 90.0).all()
        else:
            assert 0.4 < (rotations == 12.0).mean() < 0.6
    with pytest.raises(ValueError, match="ordinary_motion"):
        load_config(None, ["synthetic.ordinary_motion=1.5"])


def test_small_layers_share_renders_small_objects_moving_far(photos):
    """``synthetic.small_layers``: that share of pairs has small layers moved far (the peg case of issue 23);
    rendered, their layers cover less of the frame and move farther than the ordinary pairs' layers."""
    from doduo.train.synthetic_data import SMALL_LAYER_SHIFT, SMALL_LAYER_SIZE, small_layers

    r = small_layers(MotionRanges())
    assert r.layer_size == SMALL_LAYER_SIZE and r.layer_shift == SMALL_LAYER_SHIFT and r.max_shift == MotionRanges.max_shift
    stats = {}
    for share in (0.0, 1.0):
        cfg = SyntheticConfig(photo_dirs=["x"], small_layers=share, small_motion=0.0, photometric=False)
        ds = SyntheticDataset(photos, photos.split(10)[0], [], cfg, (96, 128), seed=5)
        areas, moves = [], []
        for n in range(60):
            p = ds.render(n)
            bg = p.valid & (p.surface == 0)
            for k in range(1, int(p.surface.max()) + 1):
                on = p.valid & (p.surface == k)
                if on.sum() >= 20 and bg.sum() >= 20:
                    areas.append((p.surface == k).mean())
                    moves.append(np.linalg.norm(np.median(p.flow[on], 0) - np.median(p.flow[bg], 0)))
        stats[share] = (np.median(areas), np.median(moves), len(areas))
    assert min(stats[0.0][2], stats[1.0][2]) >= 20, stats
    assert stats[1.0][0] < 0.5 * stats[0.0][0], stats  # smaller objects
    assert stats[1.0][1] > 1.2 * stats[0.0][1], stats  # moved farther from the background
    with pytest.raises(ValueError, match="small_layers"):
        load_config(None, ["synthetic.small_layers=-0.1"])


def test_validation_pairs_use_only_held_out_photos(photos):
    cfg = SyntheticConfig(photo_dirs=["unused"], holdout_every=10, max_layers=0, photometric=False)
    pairs = validation_pairs(photos, cfg, (64, 96), n=3)
    assert len(pairs) == 3
    for p in pairs:  # every background comes from the one held-out photo (red only)
        assert p.src[..., 0].max() > 100 and p.src[..., 1:].max() == 0 and p.dst[..., 1:].max() == 0
    train = SyntheticDataset(photos, photos.split(10)[0], [], cfg, (64, 96), seed=0)
    assert all(train.render(i).src[..., 1:].max() > 0 for i in range(10))


class _Real:
    def __getitem__(self, n):
        return {"kind": "real", "index": n}


class _Syn:
    def __len__(self):
        return 10**6

    def __getitem__(self, n):
        return {"kind": "synthetic", "index": n}


def test_mixture_homogeneous_batches_and_ratio():
    mix = MixedDataset(_Real(), _Syn(), ratio=0.75, span=4, seed=1)
    kinds = [[mix[t * 4 + i]["kind"] for i in range(4)] for t in range(400)]
    assert all(len(set(k)) == 1 for k in kinds)
    share = np.mean([k[0] == "synthetic" for k in kinds])
    assert 0.68 < share < 0.82
    with pytest.raises(ValueError):
        MixedDataset(_Real(), _Syn(), ratio=1.5, span=4, seed=1)


def test_ranks_draw_distinct_samples_that_cover_the_global_batch(tmp_path):
    from doduo.train.trainer import make_loader

    cfg = load_config(None, ["data.batch_size=3", "optim.steps=6", "data.num_workers=0"])
    mix = MixedDataset(_Real(), _Syn(), ratio=0.5, span=3 * 2, seed=1)

    class Indexed(torch.utils.data.Dataset):
        def __getitem__(self, n):
            item = mix[n]
            return {"index": item["index"], "synthetic": item["kind"] == "synthetic"}

    per_rank = [list(make_loader(Indexed(), cfg, start=2, rank=r, world=2)) for r in range(2)]
    assert len(per_rank[0]) == len(per_rank[1]) == 4  # steps 2..5
    for step, (b0, b1) in enumerate(zip(*per_rank), start=2):
        i0, i1 = set(b0["index"].tolist()), set(b1["index"].tolist())
        assert not i0 & i1  # distinct samples
        assert i0 | i1 == set(range(step * 6, step * 6 + 6))  # together: the whole global batch
        assert len(set(b0["synthetic"].tolist() + b1["synthetic"].tolist())) == 1  # ranks agree on the kind


def test_default_mixed_config_resolves_and_holds_out_photos():
    cfg = load_config(Path(__file__).parents[1] / "configs" / "default_mixed.yaml")
    assert 0 < cfg.synthetic.ratio < 1 and cfg.synthetic.holdout_every == 10
    assert cfg.data.crops_per_frame == 0 and cfg.data.frame_stride == 1
    assert not any("mbt-depth" in p for p in cfg.data.frame_dirs)
    assert isinstance(cfg.data, DataConfig)


def test_item_tensors_of_a_pair():
    rng = np.random.default_rng(0)
    item = pair_to_item(render_pair(rng, texture(0), [], (64, 96), STILL), 3)
    assert item["src"].dtype == torch.float32 and 0 <= float(item["src"].min()) and float(item["src"].max()) <= 1
    assert item["valid"].dtype == torch.bool and item["index"] == 3


def test_small_objects_move_far_with_exact_flow_and_their_own_surface():
    """``layer_size`` draws small layers; ``surface`` names each source pixel's layer (0 = background)."""
    from doduo.train.validate import SMALL_OBJECT_RANGES

    assert MotionRanges().layer_size == (0.25, 0.6)  # every earlier config's layers
    far = 0
    for seed in range(6):
        pair = render_pair(np.random.default_rng(seed), texture(seed), [texture(100 + seed)], (128, 128),
                           replace(SMALL_OBJECT_RANGES, photometric=False))
        obj = pair.surface > 0
        assert pair.surface.dtype == np.int32 and set(np.unique(pair.surface)) <= {0, 1}
        assert obj.mean() < (0.18 ** 2) * 1.01  # at most the layer's square
        err, off = warped_error(pair)[pair.valid], warped_error(pair, offset=1.5)[pair.valid]
        assert np.median(err) < 1.5 and err.mean() < 0.3 * off.mean()  # exact where valid, object pixels included
        if (obj & pair.valid).any():
            motion = np.linalg.norm(pair.flow, axis=-1)
            far += motion[obj & pair.valid].mean() > 4 * motion[~obj & pair.valid].mean()
    assert far >= 3  # the object moves, the background hardly


def test_small_object_scores_are_errors_on_the_object_only():
    import doduo
    from doduo.train.validate import small_object_pairs, small_object_scores

    photos = Path("/usr/share/backgrounds")
    if not photos.is_dir():
        pytest.skip("the selection photos (Debian backgrounds packages) are not installed")
    pairs = small_object_pairs(n=3)
    assert all(((p.surface > 0) & p.valid).sum() >= 200 for p in pairs)
    zero = small_object_scores(doduo.load("zero"), pairs)  # zero flow's error is the object's displacement
    disp = np.concatenate([np.linalg.norm(p.flow[(p.surface > 0) & p.valid], axis=-1) for p in pairs])
    assert zero["pixels"] == disp.size and abs(zero["object_epe"] - disp.mean()) < 1e-3 and disp.mean() > 20

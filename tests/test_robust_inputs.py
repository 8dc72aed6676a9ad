"""Bad or unusual inputs to the library: refused with one clear error, or handled exactly (issue 16).

Decompression bombs, 16-bit files, value ranges, integer dtypes, PIL mode F, EXIF orientation, the
pixel budget, the minimum working size, points outside the image, batches to ``match``, non-finite
weights and outputs, and ``candidate_ratio`` checked at load.
"""
from __future__ import annotations

import json
import struct
import warnings
import zlib

import numpy as np
import pytest
import torch
from PIL import Image, ImageOps
from skimage import data

import doduo
from doduo.sizing import DEFAULT_MAX_PIXELS, PixelBudgetWarning
from doduo.io import ImageInputError, read_image, to_batch
from doduo.models.matching import candidate_mask, min_grid_cells
from doduo.weights import WeightsError
from conftest import recipe_state_dict


def _png_chunk(kind: bytes, payload: bytes) -> bytes:
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload) & 0xFFFFFFFF)


def bomb_png(path, side: int = 100_000) -> None:
    """A few hundred bytes whose header claims side x side RGB pixels."""
    ihdr = struct.pack(">IIBBBBB", side, side, 8, 2, 0, 0, 0)
    path.write_bytes(b"\x89PNG\r\n\x1a\n" + _png_chunk(b"IHDR", ihdr) + _png_chunk(b"IDAT", zlib.compress(b"\0" * 64))
                     + _png_chunk(b"IEND", b""))


@pytest.fixture(scope="module")
def model(official_ckpt):
    return doduo.load(str(official_ckpt))  # 1 % candidates, the official layout


@pytest.fixture(scope="module")
def pair():
    img = data.astronaut()[:128, :160]
    return img, np.roll(img, 4, axis=1)


def test_decompression_bomb_is_one_error_before_decoding(tmp_path):
    bomb_png(tmp_path / "bomb.png")
    assert (tmp_path / "bomb.png").stat().st_size < 500
    with pytest.raises(ImageInputError, match="MAX_IMAGE_PIXELS") as err:
        read_image(tmp_path / "bomb.png")
    assert "\n" not in str(err.value) and "bomb.png" in str(err.value)


def test_16_bit_png_is_scaled_not_saturated(tmp_path):
    a = (np.arange(64 * 80).reshape(64, 80) * 12).astype(np.uint16)  # 0 .. 61428
    Image.fromarray(a).save(tmp_path / "g16.png")
    with Image.open(tmp_path / "g16.png") as im:
        assert im.mode == "I;16"
    got = to_batch(tmp_path / "g16.png")[0, 0].numpy()  # [H, W]
    assert (got >= 254.5 / 255).mean() < 0.01  # was 99.6 % at 255
    np.testing.assert_allclose(got, a / 65535.0, atol=1 / 255)


def test_value_ranges_and_dtypes_are_refused_with_the_fix(pair):
    img = pair[0]
    with pytest.raises(ImageInputError, match="divide 0..255 data by 255"):
        to_batch(img.astype(np.float32))  # a 0..255 float array
    with pytest.raises(ImageInputError, match=r"\[0, 1\]"):
        to_batch(torch.from_numpy(img).permute(2, 0, 1).float())  # 0..255 float tensor
    with pytest.raises(ImageInputError, match="integer dtype"):
        to_batch(img.astype(np.uint16))
    with pytest.raises(ImageInputError, match="integer dtype"):
        to_batch(torch.from_numpy(img).permute(2, 0, 1).long())
    f = img.astype(np.float32) / 255
    f[0, 0, 0] = 1.0005  # rounding just past 1 is accepted and clamped
    assert float(to_batch(f).max()) == 1.0
    torch.testing.assert_close(to_batch(torch.from_numpy(img).permute(2, 0, 1)), to_batch(img))  # uint8 tensor


def test_pil_mode_f_is_refused_out_of_range_and_taken_in_range(pair):
    g = pair[0][..., 0].astype(np.float32)
    with pytest.raises(ImageInputError, match="divide"):
        to_batch(Image.fromarray(g, mode="F"))
    got = to_batch(Image.fromarray(g / 255.0, mode="F"))
    np.testing.assert_allclose(got[0, 0].numpy(), g / 255.0, atol=0.5 / 255 + 1e-6)


def test_exif_orientation_is_applied(tmp_path):
    img = np.zeros((40, 64, 3), np.uint8)
    img[:8, :8] = (255, 0, 0)  # red top-left corner as stored
    exif = Image.Exif()
    exif[0x0112] = 6  # stored image is to be shown rotated 90 degrees clockwise
    Image.fromarray(img).save(tmp_path / "rot.jpg", exif=exif, quality=95)
    got = read_image(tmp_path / "rot.jpg")
    want = np.asarray(ImageOps.exif_transpose(Image.open(tmp_path / "rot.jpg")).convert("RGB"))
    assert got.shape == (64, 40, 3) and np.array_equal(got, want)
    assert got[:8, -8:, 0].mean() > 200 and got[:8, :8, 0].mean() < 50  # the red corner went to the top right
    stored = read_image(tmp_path / "rot.jpg", upright=False)  # RGB-D: kept pixel-aligned with the depth map
    assert stored.shape == (40, 64, 3) and stored[:8, :8, 0].mean() > 200


def test_articulation_mask_keeps_the_stored_layout(tmp_path):
    from doduo.articulation.depth_files import read_mask

    mask = np.zeros((40, 64), np.uint8)
    mask[:8, :8] = 255
    exif = Image.Exif()
    exif[0x0112] = 6
    Image.fromarray(mask).save(tmp_path / "mask.jpg", exif=exif, quality=95)
    got = read_mask(tmp_path / "mask.jpg")
    assert got.shape == (40, 64) and got[:8, :8].all()  # like the depth map: no EXIF rotation


def test_pixel_budget_downscales_with_a_notice(official_ckpt):
    m = doduo.load(str(official_ckpt))
    assert m.max_pixels == DEFAULT_MAX_PIXELS
    h, w = m.working_size(2000, 3000)
    assert h * w <= DEFAULT_MAX_PIXELS and h % 16 == 0 and w % 16 == 0 and abs(w / h - 1.5) < 0.05
    for size in ((480, 854), (500, 741), (320, 480), (256, 256), (600, 800)):  # normal sizes: as before
        assert m.working_size(*size) == tuple(16 * round(s / 16) for s in size)
    assert m.working_size(720, 1280) == (528, 960) and m.budget_notice(480, 854) is None
    assert doduo.load(str(official_ckpt), max_pixels=None).working_size(2000, 3000) == (2000, 3008)
    assert doduo.load(str(official_ckpt), max_pixels=0).max_pixels is None
    small = doduo.load(str(official_ckpt), max_pixels=128 * 160)
    img = data.astronaut()[:256, :320]
    with pytest.warns(PixelBudgetWarning, match="pixel budget of 20480.*160x128.*max_pixels"):
        flow = small.flow(img, np.roll(img, 8, axis=1))
    assert flow.shape == (1, 2, 256, 320)
    fixed = doduo.load(str(official_ckpt), resolution=(128, 160))  # the same working size, asked for
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # an explicit resolution gives no notice
        torch.testing.assert_close(flow, fixed.flow(img, np.roll(img, 8, axis=1)))


def test_tiny_inputs_run_at_a_minimum_working_size(tmp_path, model, recipe_sd):
    assert min_grid_cells(0.01) == 101 and min_grid_cells(0.1) == 11
    sem = torch.randn(1, 101, 8)
    assert int((~candidate_mask(sem, torch.randn(1, 101, 8), 0.01)).sum(-1).min()) == 2  # the bound is exact
    assert int((~candidate_mask(sem[:, :100], torch.randn(1, 100, 8), 0.01)).sum(-1).max()) == 1
    seed1 = recipe_state_dict(1)
    other = {k: (seed1[k] if k.startswith("unimatch.") else v) for k, v in recipe_sd.items()}
    torch.save({"state_dict": other}, tmp_path / "other.pth")
    model2 = doduo.load(str(tmp_path / "other.pth"))  # same prior, other flow weights
    img = data.astronaut()[::8, ::8][:64, :64]
    dst = np.roll(img, 2, axis=1)
    assert model.working_size(64, 64) == (96, 96)
    r1, r2 = model.predict(img, dst), model2.predict(img, dst)
    assert r1.flow.shape == (1, 2, 64, 64) and r1.working_size == (96, 96)
    assert float((r1.flow - r2.flow).abs().max()) > 0.1  # the flow network matters
    assert float(r1.peak_probability.min()) < 0.999
    old1, old2 = (doduo.model.DoduoModel(m.net) for m in (model, model2))
    old1.min_pixels = old2.min_pixels = 0  # the former behaviour: one candidate per cell
    o1, o2 = old1.predict(img, dst), old2.predict(img, dst)
    assert torch.equal(o1.flow, o2.flow) and float(o1.peak_probability.min()) == 1.0
    with pytest.raises(ValueError, match="single candidate"):
        doduo.load(str(tmp_path / "other.pth"), resolution=(64, 64))


def test_match_refuses_points_outside_and_batches(model, pair):
    img, dst = pair
    m = model.match(img, dst, [[0, 0], [159.5, 127.5], [-0.5, -0.5]])  # the edges are inside
    assert m.points.shape == (3, 2)
    with pytest.raises(ValueError, match=r"point 1 \(160\.5, 3\) is outside the 160x128 source image"):
        model.match(img, dst, [[3, 3], [160.5, 3]])
    batch = torch.from_numpy(np.stack([img, dst])).permute(0, 3, 1, 2).float() / 255
    with pytest.raises(ValueError, match="batch of 2"):
        model.match(batch, batch, [[3, 3]])
    with pytest.raises(ValueError, match="batch of 2"):
        list(model.match_frames(img, [batch], [[3, 3]]))
    with pytest.raises(ValueError, match="outside"):
        model.match_from(model.predict(img, dst), [[3, 200]])
    with pytest.raises(ValueError, match="outside"):
        doduo.load("zero").match(img, dst, [[-1, 3]])


def test_non_finite_weights_and_outputs_are_errors(tmp_path, recipe_sd, pair):
    bad = dict(recipe_sd)
    key = next(k for k in bad if k.startswith("unimatch.") and k.endswith("weight"))
    bad[key] = bad[key].clone()
    bad[key].view(-1)[0] = float("nan")
    torch.save({"state_dict": bad}, tmp_path / "nan.pth")
    with pytest.raises(WeightsError, match="NaN or infinite"):
        doduo.load(str(tmp_path / "nan.pth"))
    torch.save({"state_dict": recipe_sd}, tmp_path / "ok.pth")
    m = doduo.load(str(tmp_path / "ok.pth"))
    with torch.no_grad():
        next(p for n, p in m.net.named_parameters() if n.startswith("unimatch.")).fill_(float("nan"))
    with pytest.raises(RuntimeError, match="NaN or infinite"):
        m.flow(*pair)
    with pytest.raises(RuntimeError, match="NaN or infinite"):
        m.match(*pair, [[3, 3]])


@pytest.mark.parametrize("ratio", [0, -0.1, 1.5, "a lot"])
def test_candidate_ratio_is_validated_at_load(tmp_path, recipe_sd, ratio):
    torch.save({"state_dict": recipe_sd}, tmp_path / "r.pth")
    (tmp_path / "r.pth.json").write_text(json.dumps({"candidate_ratio": ratio}))
    with pytest.raises(WeightsError, match=r"candidate_ratio must be in \(0, 1\]"):
        doduo.load(str(tmp_path / "r.pth"))


def test_damaged_weights_cache_names_the_file_and_the_fix(tmp_path, monkeypatch):
    from doduo.backbones import MissingWeightsError
    from doduo.backbones.dinov2_onnx import cached_weights_path, load_dinov2_vits14

    monkeypatch.setenv("DODUO_CACHE", str(tmp_path))
    path = cached_weights_path()
    path.write_bytes(b"\x10\x00\x00\x00\x00\x00\x00\x00{truncated")
    with pytest.raises(MissingWeightsError, match="damaged.*delete that file and it is rebuilt") as err:
        load_dinov2_vits14()
    assert str(path) in str(err.value) and "\n" not in str(err.value)
    (tmp_path / "dino_vits8.pth").write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(MissingWeightsError, match="cannot read the weights file .*dino_vits8.pth"):
        doduo.backbones.build_backbone("dino_vits8", cache=tmp_path)

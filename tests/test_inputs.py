"""Input handling and the resolution policy of flow()."""
from __future__ import annotations

import numpy as np
import pytest
import torch
from PIL import Image
from skimage import data

import doduo
from doduo.io import ImageInputError, read_flo, to_batch, write_flo


@pytest.fixture(scope="module")
def model(official_ckpt):
    return doduo.load(str(official_ckpt))


def test_input_forms_agree(tmp_path, model):
    img = data.astronaut()[:128, :160]
    dst = np.roll(img, 4, axis=1)
    Image.fromarray(img).save(tmp_path / "a.png")
    Image.fromarray(dst).save(tmp_path / "b.png")
    ref = model.flow(img, dst)
    assert ref.shape == (1, 2, 128, 160) and ref.dtype == torch.float32
    t = lambda a: torch.from_numpy(a).permute(2, 0, 1).float() / 255  # noqa: E731
    for s, d in ((tmp_path / "a.png", tmp_path / "b.png"), (Image.fromarray(img), Image.fromarray(dst)), (t(img), t(dst)), (t(img)[None], t(dst)[None])):
        torch.testing.assert_close(model.flow(s, d), ref)


def test_grayscale_and_rgba_are_converted():
    g = data.camera()[:64, :64]
    assert to_batch(g).shape == (1, 3, 64, 64)
    rgba = np.dstack([data.astronaut()[:64, :64], np.full((64, 64), 7, np.uint8)])
    torch.testing.assert_close(to_batch(rgba), to_batch(data.astronaut()[:64, :64]))


def test_bad_inputs_give_clear_errors(tmp_path, model):
    img = data.astronaut()[:128, :160]
    with pytest.raises(ImageInputError, match="differ"):
        model.flow(img, img[:112])
    with pytest.raises(ImageInputError, match="too small"):
        model.flow(img[:8, :8], img[:8, :8])
    nan = img.astype(np.float32) / 255
    nan[0, 0, 0] = np.nan
    with pytest.raises(ImageInputError, match="NaN"):
        model.flow(nan, nan)
    (tmp_path / "x.png").write_bytes(b"garbage")
    with pytest.raises(ImageInputError, match="cannot decode"):
        model.flow(tmp_path / "x.png", img)
    with pytest.raises(ImageInputError, match="not found"):
        model.flow(tmp_path / "missing.png", img)
    with pytest.raises(ValueError, match=r"\[N, 2\]"):
        model.match(img, img, np.zeros((3, 3)))


def test_odd_sizes_are_resized_and_flow_rescaled(model):
    """An input that is not a multiple of 16 runs at the nearest multiples; flow comes back in input pixels."""
    img = data.astronaut()[::2, ::2][:100, :150]
    assert model.working_size(100, 150) == (96, 144)
    flow = model.flow(img, img)
    assert flow.shape == (1, 2, 100, 150)
    fixed = doduo.load("zero", resolution=(64, 64))
    assert fixed.working_size(100, 150) == (64, 64)
    with pytest.raises(ValueError, match="multiples"):
        model.__class__(model.net, resolution=(65, 64))  # Doduo needs multiples of 16


def test_flo_round_trip(tmp_path):
    f = np.random.default_rng(0).normal(size=(2, 5, 7)).astype(np.float32)
    write_flo(tmp_path / "f.flo", f)
    np.testing.assert_array_equal(read_flo(tmp_path / "f.flo"), np.moveaxis(f, 0, -1))


def test_empty_batches_and_meta_tensors_are_refused_in_one_line():
    import doduo
    from doduo.io import ImageInputError

    model = doduo.load("zero")
    for bad, says in ((torch.rand(0, 3, 64, 96), "batch is empty"), (torch.empty(1, 3, 64, 96, device="meta"), "meta device")):
        with pytest.raises(ImageInputError, match=says) as exc:
            model.flow(bad, bad)
        assert "\n" not in str(exc.value)

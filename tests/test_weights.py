"""The weights schema: written and read back equal, old files still read, invalid metadata one clear line."""
from __future__ import annotations

import json

import pytest
import torch
from safetensors.torch import save_file

import doduo
from doduo.models.doduo_net import DoduoNet
from doduo.pretrained import bundled_weights
from doduo.weights import FORMAT, WeightsError, WeightsMeta, read_weights, trainable_state, write_weights


def _net_state(upsampler: str = "bilinear") -> dict[str, torch.Tensor]:
    torch.manual_seed(0)
    return trainable_state(DoduoNet(None, upsampler=upsampler))


def test_write_then_read_is_equal(tmp_path):
    sd = _net_state("convex")
    meta = WeightsMeta(prior=None, candidate_ratio=0.25, upsampler="convex", trained_steps=40, trained_steps_total=140,
                       init="stage1.safetensors", train_resolution=(64, 96), extra={"note": "stage 2"})
    path = write_weights(tmp_path / "w.safetensors", sd, meta, sidecar_extra={"train_config": {"seed": 3}})
    sd2, meta2 = read_weights(path)
    assert meta2 == meta and meta2.train_resolution == (64, 96) and meta2.total_steps() == 140
    assert sd2.keys() == sd.keys() and all(torch.equal(sd2[k], v) for k, v in sd.items())
    side = json.loads((tmp_path / "w.json").read_text())
    assert side == {**meta.to_dict(), "train_config": {"seed": 3}} and side["format"] == FORMAT
    assert list(side)[:3] == ["format", "prior", "candidate_ratio"]
    (tmp_path / "w.json").unlink()  # the safetensors metadata alone is enough
    assert read_weights(path)[1] == meta
    model = doduo.load(str(path))
    assert model.net.upsampler is not None and model.net.candidate_ratio == 0.25 and model.net.dino is None


def test_written_files_get_the_umask_mode_not_the_writers_private_one(tmp_path):
    """safetensors' save_file recreates its file as 0600; a released weights file must stay readable (umask)."""
    import os
    import stat

    old = os.umask(0o022)
    try:
        path = write_weights(tmp_path / "w.safetensors", _net_state(), WeightsMeta(prior=None, candidate_ratio=0.25))
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "w.json").stat().st_mode) == 0o644


def test_files_of_the_previous_writer_still_read(tmp_path):
    """The metadata exactly as training wrote it before this module (`"format": "doduo-net/1"`)."""
    sd = _net_state("convex")
    config = {"format": "doduo-net/1", "prior": None, "candidate_ratio": 0.1, "upsampler": "convex", "stride": 8,
              "input_multiple": 16, "trained_steps": 1750, "trained_steps_total": 7050,
              "init": "src/doduo/weights/doduo_dinov2s14.safetensors", "train_resolution": [192, 256]}
    save_file(sd, tmp_path / "old.safetensors", metadata={"doduo_config": json.dumps(config)})
    _, meta = read_weights(tmp_path / "old.safetensors")
    assert meta.to_dict() == {**config, "updater": "none"} and meta.extra == {}  # the updater came later: inferred
    assert doduo.load(str(tmp_path / "old.safetensors")).net.upsampler is not None


def test_files_without_metadata_get_an_inferred_meta(tmp_path, recipe_sd):
    torch.save({"cur_step": 1, "state_dict": recipe_sd}, tmp_path / "official.pth")
    _, meta = read_weights(tmp_path / "official.pth")
    assert (meta.prior, meta.candidate_ratio, meta.upsampler, meta.trained_steps) == ("dino_vits8", 0.01, "bilinear", None)
    assert meta.total_steps() == 0 and meta.format == FORMAT


def test_bundled_file_reads_with_its_recorded_fields():
    sd, meta = read_weights(bundled_weights())
    side = json.loads(bundled_weights().with_suffix(".json").read_text())
    recorded = {k: v for k, v in side.items() if k != "train_config"}
    # older files do not record the upsampler or the updater: both are inferred from the tensors
    assert meta.to_dict() == {**recorded, "upsampler": meta.upsampler, "updater": meta.updater}
    assert meta.upsampler == side.get("upsampler", "bilinear") and meta.prior == "dinov2_vits14"
    assert meta.trained_steps_total >= meta.trained_steps > 0 and not any(k.startswith("dino.") for k in sd)


def test_unknown_format_version_says_to_upgrade(tmp_path):
    save_file(_net_state(), tmp_path / "new.safetensors", metadata={"doduo_config": json.dumps({"format": "doduo-net/2"})})
    with pytest.raises(WeightsError) as err:
        read_weights(tmp_path / "new.safetensors")
    msg = str(err.value)
    assert "new.safetensors" in msg and "'doduo-net/2'" in msg and "reads (doduo-net/1)" in msg
    assert "upgrade doduo" in msg and "\n" not in msg


@pytest.mark.parametrize("field, value, says", [
    ("trained_steps", "many", "trained_steps must be a non-negative integer"),
    ("trained_steps", -1, "trained_steps must be a non-negative integer"),
    ("stride", 0, "stride must be a positive integer"),
    ("train_resolution", [192], r"train_resolution must be \[H, W\]"),
    ("upsampler", "bicubic", "unknown upsampler 'bicubic'"),
    ("prior", 14, "prior must be a backbone name"),
    ("trained_steps_total", 3, r"trained_steps_total \(3\) is below trained_steps \(10\)"),
])
def test_invalid_metadata_is_one_line_naming_the_field(tmp_path, field, value, says):
    config = {"format": FORMAT, "trained_steps": 10, field: value}
    save_file(_net_state(), tmp_path / "bad.safetensors", metadata={"doduo_config": json.dumps(config)})
    with pytest.raises(WeightsError, match=says) as err:
        read_weights(tmp_path / "bad.safetensors")
    assert str(err.value).startswith(str(tmp_path / "bad.safetensors")) and "\n" not in str(err.value)


def test_damaged_file_is_one_line(tmp_path):
    path = write_weights(tmp_path / "w.safetensors", _net_state(), WeightsMeta(prior=None))
    path.write_bytes(path.read_bytes()[:200])  # truncated
    with pytest.raises(WeightsError, match="cannot read .*w.safetensors as safetensors.*damaged") as err:
        read_weights(path)
    assert "\n" not in str(err.value)
    with pytest.raises(FileNotFoundError, match="weights file not found"):
        read_weights(tmp_path / "missing.safetensors")


def test_writer_refuses_what_it_could_not_read_back(tmp_path):
    with pytest.raises(ValueError, match="must end with .safetensors"):
        write_weights(tmp_path / "w.pt", _net_state(), WeightsMeta())
    with pytest.raises(ValueError, match="shadow metadata fields"):
        write_weights(tmp_path / "w.safetensors", _net_state(), WeightsMeta(), sidecar_extra={"prior": "x"})
    with pytest.raises(WeightsError, match="shadow schema fields"):
        WeightsMeta(extra={"stride": 4})
    assert not list(tmp_path.iterdir())

"""bf16 only where it is native: the automatic choices avoid emulated bfloat16, explicit requests are warned."""
from __future__ import annotations

import platform
import warnings

import pytest
import torch

from doduo import precision
from doduo.train.trainer import resolve_amp


@pytest.fixture
def cpu_without_bf16(monkeypatch):
    monkeypatch.setattr(platform, "machine", lambda: "x86_64")
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False, raising=False)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False, raising=False)


def test_emulated_bf16_is_an_x86_cpu_without_avx512_bf16_or_amx(cpu_without_bf16, monkeypatch):
    assert precision.emulated_bf16("cpu") and not precision.emulated_bf16("meta")
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: True, raising=False)
    assert not precision.emulated_bf16("cpu")
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False, raising=False)
    assert not precision.emulated_bf16("cpu")  # not known to be slow elsewhere


def test_auto_amp_avoids_emulated_bf16_and_explicit_bf16_is_warned(cpu_without_bf16, monkeypatch):
    cpu = torch.device("cpu")
    assert resolve_amp("auto", cpu) is None and resolve_amp("none", cpu) is None
    with pytest.warns(UserWarning, match="no native bfloat16"):
        assert resolve_amp("bf16", cpu) is torch.bfloat16
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: True, raising=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert resolve_amp("auto", cpu) is torch.bfloat16 and resolve_amp("bf16", cpu) is torch.bfloat16


def test_inference_bf16_on_emulating_cpu_is_warned(cpu_without_bf16):
    from fakes import tiny_model

    net = tiny_model().net
    from doduo.model import DoduoModel

    with pytest.warns(UserWarning, match="no native bfloat16.*drop bf16"):
        DoduoModel(net, bf16=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        DoduoModel(net, bf16=False)


def test_prior_bf16_runs_in_float32_where_bf16_is_emulated(cpu_without_bf16, tmp_path):
    from fakes import TinyBackbone

    from doduo.models.doduo_net import DoduoNet
    from doduo.train import Trainer, load_config

    cfg = load_config(None, ["model.backbone=tiny", "model.prior_bf16=true", "model.candidate_ratio=0.25",
                             "synthetic.ratio=1.0", "device=cpu", f"out_dir={tmp_path / 'run'}", "progress=false"])
    bb = TinyBackbone()
    trainer = Trainer(cfg, net=DoduoNet(bb, candidate_ratio=0.25), backbone=bb, clips=[])
    with pytest.warns(UserWarning, match="model.prior_bf16: this CPU has no native bfloat16.*float32"):
        provider = trainer._provider()
    assert provider.bf16 is False and trainer.amp is None  # amp=auto: float32 here

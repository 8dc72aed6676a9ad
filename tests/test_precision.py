"""bf16 only where it is native: the automatic choices avoid emulated bfloat16, explicit requests are warned."""
from __future__ import annotations

import platform
import warnings

import pytest
import torch

from doduo import precision
from doduo.train.trainer import resolve_amp


def x86_cpu(monkeypatch, avx512_bf16: bool) -> None:
    """Pretend to be an x86 CPU without AMX, with or without AVX512-BF16."""
    monkeypatch.setattr(platform, "machine", lambda: "x86_64")
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16, raising=False)
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False, raising=False)


@pytest.fixture
def cpu_without_bf16(monkeypatch):
    x86_cpu(monkeypatch, False)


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


@pytest.fixture
def cpu_with_bf16(monkeypatch):
    x86_cpu(monkeypatch, True)


def test_auto_runs_the_features_in_bf16_only_where_bf16_is_native(cpu_without_bf16, monkeypatch):
    assert not precision.native_bf16("cpu") and precision.resolve_bf16("auto", "cpu") is False
    assert precision.resolve_bf16(True, "cpu") == "prior" and precision.resolve_bf16(False, "cpu") is False
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: True, raising=False)
    assert precision.native_bf16("cpu") and precision.resolve_bf16("auto", "cpu") == "features"
    assert not precision.native_bf16("meta") and precision.resolve_bf16("auto", "meta") is False
    monkeypatch.setattr(platform, "machine", lambda: "aarch64")  # not known either way: float32
    assert not precision.native_bf16("cpu") and precision.resolve_bf16("auto", "cpu") is False
    with pytest.raises(ValueError, match="bf16 must be one of False, True, 'prior', 'features', 'all', 'auto', got 'fp16'"):
        precision.resolve_bf16("fp16", "cpu")


def _tiny_doduo(**options):
    from fakes import TinyBackbone

    from doduo.model import DoduoModel
    from doduo.models.doduo_net import DoduoNet

    torch.manual_seed(0)
    return DoduoModel(DoduoNet(TinyBackbone(), candidate_ratio=0.25), resolution=(64, 64), **options)


def test_auto_mode_follows_the_device_and_falls_back_on_networks_without_features(cpu_with_bf16, monkeypatch):
    from fakes import tiny_model

    from doduo.model import DoduoModel

    model = _tiny_doduo(bf16="auto")
    assert model.bf16 == "features" and model.net.features_bf16 and model.bf16_request == "auto"
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False, raising=False)
    model.to("cpu")  # resolved again for the device it moves to
    assert model.bf16 is False and not model.net.features_bf16
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: True, raising=False)
    assert DoduoModel(tiny_model().net, bf16="auto").bf16 is False  # a semantic baseline has no CNN or transformer
    with pytest.raises(ValueError, match="bf16='features' needs a Doduo network.*use bf16=True or 'all'"):
        DoduoModel(tiny_model().net, bf16="features")


def test_features_mode_runs_the_encoder_and_transformer_in_bf16_and_the_rest_in_float32(monkeypatch):
    import doduo.models.doduo_net as doduo_net

    seen = {}

    def record(name):
        def hook(module, args, out) -> None:  # returns None: the output is kept
            seen.setdefault(name, (out[0] if isinstance(out, tuple) else out).dtype)
        return hook

    calls = []
    match = doduo_net.match_candidates

    def spy(f_src, f_dst, *args, **kwargs):
        calls.append((f_src.dtype, f_dst.dtype, torch.is_autocast_enabled("cpu")))
        return match(f_src, f_dst, *args, **kwargs)

    monkeypatch.setattr(doduo_net, "match_candidates", spy)
    fp32, feats = _tiny_doduo(bf16=False), _tiny_doduo(bf16="features")
    net = feats.net
    net.unimatch.backbone.register_forward_hook(record("encoder"))
    net.unimatch.transformer.layers[0].cross_attn_ffn.mlp.register_forward_hook(record("transformer"))
    grid = net.dino.forward_grid

    def prior(*args, **kwargs):
        out = grid(*args, **kwargs)
        seen.setdefault("prior", out.dtype if not torch.is_autocast_enabled("cpu") else "autocast")
        return out

    monkeypatch.setattr(net.dino, "forward_grid", prior)
    g = torch.Generator().manual_seed(1)
    a = torch.rand(1, 3, 64, 64, generator=g)
    b = torch.roll(a, (8, 8), (2, 3))
    calls.clear()
    out, ref = feats.predict(a, b), fp32.predict(a, b)
    assert seen == {"encoder": torch.bfloat16, "transformer": torch.bfloat16, "prior": torch.float32}
    assert calls[0] == (torch.float32, torch.float32, False)  # the matching: float32 features, no autocast
    assert out.flow.dtype == torch.float32
    # bf16 features change the flow a little, not its substance (random weights: a loose bound)
    assert (out.flow - ref.flow).abs().median() < 0.5 and not torch.equal(out.flow, ref.flow)

"""doduo.load: registry names, checkpoint formats, key mapping and clear errors."""
from __future__ import annotations

import pickle

import pytest
import torch
from safetensors.torch import save_file

import doduo
from doduo.weights import WeightsError, map_official_keys


def test_registry_lists_required_names():
    names = doduo.list_models()
    for n in ("doduo", "doduo-official", "dinov2-softargmax", "dino-softargmax", "zero", "dis", "farneback"):
        assert n in names
    assert doduo.DEFAULT_MODEL == "doduo"


def test_unknown_name_and_missing_file():
    with pytest.raises(KeyError, match="neither a model name"):
        doduo.load("no-such-model")


def test_bare_state_dict_and_wrapped_prefixes_and_safetensors(tmp_path, recipe_sd, reference):
    ref = doduo.load(str(_official(tmp_path, recipe_sd))).flow(reference["a_src"], reference["a_dst"])
    bare = tmp_path / "bare.pth"
    torch.save({"module.model." + k: v for k, v in recipe_sd.items()}, bare)  # DDP + hub wrapper
    st = tmp_path / "w.safetensors"
    save_file(dict(recipe_sd), st)
    for path in (bare, st):
        flow = doduo.load(str(path)).flow(reference["a_src"], reference["a_dst"])
        torch.testing.assert_close(flow, ref)


def _official(tmp_path, sd):
    p = tmp_path / "official.pth"
    torch.save({"cur_step": 1, "cur_epoch": 0, "state_dict": sd, "optimizer": {}, "scheduler": {}}, p)
    return p


def test_mismatched_checkpoint_names_missing_and_unexpected_keys(tmp_path, recipe_sd):
    sd = dict(recipe_sd)
    sd.pop("unimatch.backbone.conv2.bias")
    sd["unimatch.extra.weight"] = torch.zeros(1)
    with pytest.raises(WeightsError, match=r"missing \['unimatch.backbone.conv2.bias'\].*unexpected \['unimatch.extra.weight'\]"):
        doduo.load(str(_official(tmp_path, sd)))
    with pytest.raises(WeightsError, match="not a Doduo checkpoint"):
        map_official_keys({"encoder.conv.weight": torch.zeros(1)})


def test_corrupt_and_pickled_code_files_are_refused(tmp_path):
    bad = tmp_path / "corrupt.pth"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(WeightsError, match="cannot read"):
        doduo.load(str(bad))

    class Evil:
        def __reduce__(self):
            return (print, ("pwned",))

    evil = tmp_path / "evil.pth"
    with open(evil, "wb") as f:
        pickle.dump({"state_dict": Evil()}, f)
    with pytest.raises(WeightsError, match="weights_only=True"):
        doduo.load(str(evil))
    st = tmp_path / "bad.safetensors"
    st.write_bytes(b"\x00" * 20)
    with pytest.raises(WeightsError, match="safetensors"):
        doduo.load(str(st))


def test_official_name_offline_says_what_to_do(monkeypatch, tmp_path):
    monkeypatch.setenv("DODUO_CACHE", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="doduo download doduo-official"):
        doduo.load("doduo-official")


def test_official_download_goes_through_the_hub_only_when_asked(monkeypatch, tmp_path, recipe_sd):
    """`doduo download doduo-official` path: snapshot from hf://stevetod/doduo, wrapped names stripped."""
    import sys
    import types

    hub_dir = tmp_path / "hub"
    hub_dir.mkdir()
    torch.save({"state_dict": {"model." + k: v for k, v in recipe_sd.items()}}, hub_dir / "doduo.ckpt")
    calls = []
    fake = types.ModuleType("huggingface_hub")
    fake.snapshot_download = lambda repo, **kw: calls.append(repo) or str(hub_dir)
    monkeypatch.setitem(sys.modules, "huggingface_hub", fake)
    monkeypatch.setenv("DODUO_CACHE", str(tmp_path / "cache"))
    with pytest.raises(FileNotFoundError):
        doduo.load("doduo-official")  # offline by default: no hub call
    assert calls == []
    model = doduo.load("doduo-official", download=True)
    assert calls == ["stevetod/doduo"] and model.name == "doduo-official"
    assert (tmp_path / "cache" / "doduo-official.pth").is_file()
    doduo.load("doduo-official")  # now from the cache, no second download
    assert calls == ["stevetod/doduo"]

"""The registry pattern: every model and backbone name builds or resolves its weights; patterns, unknown
names and downloads."""
from __future__ import annotations

import io
import urllib.request

import pytest
import skimage.data
import torch

import doduo
from doduo.backbones import BACKBONES, MissingWeightsError, build_backbone
from doduo.cli import main
from doduo.interface import CorrespondenceModel
from doduo.hub import MODELS, UnknownNameError, downloadable, get_spec, specs
from doduo.weights.sources import BundledFile, CacheFile, NoWeights, UrlSource

SHIFT = 8  # px, the content moves right
TOLERANCE = {"dinov2-softargmax": 2.0}  # px; the coarse semantic baseline measured a median of 6.77 px here


def _shifted_pair(size: int = 192):
    img = skimage.data.astronaut()
    return img[100:100 + size, 140:140 + size], img[100:100 + size, 140 - SHIFT:140 - SHIFT + size]


@pytest.mark.parametrize("name", doduo.list_models())
def test_every_model_builds_or_names_its_missing_weights(name, tmp_path, monkeypatch):
    """Offline entries build and follow a shift; entries whose weights are downloads say how to get them."""
    spec = get_spec(name)
    assert spec.name == name and spec.description and "\n" not in spec.describe_weights()
    if spec.weights.online:  # doduo-official, dino-softargmax: nothing in an empty cache
        monkeypatch.setenv("DODUO_CACHE", str(tmp_path))
        assert spec.locate() is None
        with pytest.raises(MissingWeightsError, match="doduo download|dino_deitsmall8_pretrain.pth") as err:
            doduo.load(name)
        assert "\n" not in str(err.value)
        return
    model = doduo.load(name)
    # a name with a default refinement (doduo: DIS from the network's flow) says so in its display name
    assert isinstance(model, CorrespondenceModel) and model.name == (f"{name}+{spec.refine}" if spec.refine else name)
    src, dst = _shifted_pair()
    with torch.no_grad():
        flow = model.flow(src, dst)[0, :, 32:-32, 32:-32]  # [2, h, w], away from the borders
    if name == "zero":
        assert torch.count_nonzero(flow) == 0
    else:
        tol = TOLERANCE.get(name, 1.0)
        assert abs(flow[0].median().item() - SHIFT) < tol and abs(flow[1].median().item()) < tol, name


def test_weight_sources_are_structured():
    kinds = {s.name: type(s.weights) for s in specs()}
    assert kinds["doduo"] is BundledFile and kinds["doduo-official"] is CacheFile
    assert kinds["dino-softargmax"] is UrlSource and kinds["zero"] is NoWeights
    assert get_spec("doduo").locate() == get_spec("doduo").weights.path() and get_spec("doduo").locate().is_file()
    assert get_spec("dino-softargmax").weights is BACKBONES.get("dino_vits8").weights  # one source, two names
    assert list(downloadable()) == ["dino-softargmax", "dino_vits8", "doduo-official"]


def test_list_models_pattern_and_unknown_names():
    assert doduo.list_models("dino*") == ["dino-softargmax", "dinov2-softargmax"]
    assert doduo.list_models("*flow*") == [] and doduo.list_models() == sorted(doduo.list_models())
    assert set(doduo.list_models()) == {"doduo", "doduo-official", "dinov2-softargmax", "dino-softargmax", "zero", "dis",
                                        "farneback"}
    for lookup, what in ((get_spec, "model"), (BACKBONES.get, "backbone")):
        with pytest.raises(UnknownNameError) as err:
            lookup("resnet50")
        assert isinstance(err.value, KeyError) and isinstance(err.value, ValueError)
        assert str(err.value).startswith(f"unknown {what} 'resnet50'; choose one of ")
    assert "dinov2_vits14" in str(err.value) and "resnet50" not in MODELS
    with pytest.raises(UnknownNameError, match="neither a model name"):
        doduo.load("resnet50")


def test_every_backbone_builds_and_names_its_missing_weights(tmp_path):
    assert BACKBONES.names() == ["dino_vits8", "dinov2_vits14"]
    for name in BACKBONES.names():
        random = build_backbone(name, pretrained=False, cache=tmp_path)
        assert random.name == name and not any(p.requires_grad for p in random.parameters())
    with pytest.raises(MissingWeightsError, match="doduo download dino_vits8"):
        build_backbone("dino_vits8", cache=tmp_path)
    assert BACKBONES.get("dino_vits8").locate(tmp_path) is None


def test_download_command_calls_the_spec(tmp_path, monkeypatch, capsys):
    """`doduo download NAME` for a backbone (and the model that uses it): fetched, checked, cached."""
    sd = build_backbone("dino_vits8", pretrained=False).state_dict()
    good, bad = io.BytesIO(), io.BytesIO()
    torch.save(sd, good)
    torch.save({k: v for k, v in list(sd.items())[1:]}, bad)  # one tensor short
    served = [bad]
    monkeypatch.setattr(urllib.request, "urlopen", lambda url, timeout: io.BytesIO(served[0].getvalue()))
    monkeypatch.setenv("DODUO_CACHE", str(tmp_path))
    assert main(["download", "dino-softargmax"]) == 1  # the check refuses the file before it lands
    assert "does not fit dino_vits8" in capsys.readouterr().err and not list(tmp_path.iterdir())
    served[0] = good
    assert main(["download", "dino_vits8"]) == 0
    assert capsys.readouterr().out.strip() == str(tmp_path / "dino_vits8.pth")
    assert get_spec("dino-softargmax").locate() == tmp_path / "dino_vits8.pth"
    with pytest.raises(SystemExit):  # argparse: not a downloadable name
        main(["download", "zero"])
    with pytest.raises(ValueError, match="zero has no online source"):
        get_spec("zero").download()

"""One CLI grammar (issue 14): training under `doduo train`, every benchmark under `doduo eval`, the same
model options on every command that loads a model, and a clear usage error for a command name that is gone."""
from __future__ import annotations

import argparse
import json

import numpy as np
import pytest
import torch
from PIL import Image
from safetensors.torch import load_file
from skimage import data

import doduo.train.release as train_release
from doduo.cli import build_parser, main
from doduo.cli.common import method_options, model_options
from doduo.models.doduo_net import DoduoNet
from doduo.weights import read_weights
from fakes import TinyBackbone
from test_robust_runs import _train, video  # noqa: F401 - video: the tiny run's clip (a fixture)

SHARED = ["--model", "zero", "--device", "cpu", "--resolution", "32", "48", "--bf16", "--max-pixels", "0"]
MODEL_OPTIONS = {"--model", "--resolution", "--bf16", "--device", "--max-pixels"}

# every command that loads a model, with its required arguments
MODEL_COMMANDS = {
    "match": ["match", "a.png", "b.png", "-o", "out"],
    "view": ["view", "a.png", "b.png"],
    "export": ["export", "-o", "flow.onnx"],
    "track": ["track", "v.mp4", "--grid", "2", "-o", "out"],
    "articulation": ["articulation"],
    "eval tapvid": ["eval", "tapvid", "--data", "d.pkl", "--json", "r.json"],
    "eval flow": ["eval", "flow", "--json", "r.json"],
    "eval articulation": ["eval", "articulation"],
    "eval manipulation": ["eval", "manipulation"],
}


def _leaf_parsers(parser: argparse.ArgumentParser, path: tuple = ()) -> dict[str, argparse.ArgumentParser]:
    """Every (nested) command's parser, by its command line, e.g. ``{"eval flow": ...}``."""
    out = {" ".join(path): parser} if path else {}
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.update(_leaf_parsers(sub, path + (name,)))
    return out


def _options(parser: argparse.ArgumentParser) -> set[str]:
    return {s for a in parser._actions for s in a.option_strings}


@pytest.mark.parametrize("path", [
    "train run", "train cache", "train plot", "train release", "train validate",
    "eval flow", "eval tapvid", "eval castle-pickle", "eval articulation", "eval manipulation", "articulation render",
])
def test_each_new_command_has_help(path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(path.split() + ["--help"])
    assert exc.value.code == 0 and f"usage: doduo {path}" in capsys.readouterr().out


@pytest.mark.parametrize("argv, handler", [
    (["train", "run", "c.yaml", "optim.steps=3", "--resume"], "_train"),
    (["train", "cache", "c.yaml", "--batch", "2"], "_cache"),
    (["train", "plot", "runs/a", "-o", "a.png"], "_plot"),
    (["train", "release", "runs/a", "-o", "a.safetensors", "--steps-before", "5"], "_release"),
    (["train", "validate", "doduo", "zero"], "_validate"),
    (["eval", "flow", "--json", "r.json"], "_flow"),
    (["eval", "castle-pickle", "c.pkl"], "_castle_pickle"),
])
def test_new_commands_dispatch(argv, handler):
    args = build_parser().parse_args(argv)
    assert args.func.__name__ == handler


@pytest.mark.parametrize("argv, overrides", [
    (["train", "run", "c.yaml", "--resume", "threads=2"], ["threads=2"]),  # argparse alone refuses this order
    (["train", "run", "c.yaml", "seed=1", "--resume", "threads=2"], ["seed=1", "threads=2"]),
    (["train", "cache", "c.yaml", "--batch", "2", "seed=1"], ["seed=1"]),
])
def test_overrides_may_follow_options(argv, overrides, monkeypatch):
    import doduo.cli.train_cmd as train_cmd

    seen = {}
    monkeypatch.setattr(train_cmd, "_train", lambda args: seen.setdefault("o", args.overrides) and 0)
    monkeypatch.setattr(train_cmd, "_cache", lambda args: seen.setdefault("o", args.overrides) and 0)
    assert main(argv) == 0 and seen["o"] == overrides


def test_stray_arguments_are_still_refused(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["train", "run", "c.yaml", "--resume", "--frobnicate"])
    assert exc.value.code == 2 and "unrecognized arguments: --frobnicate" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["eval", "flow", "--json", "r.json", "seed=1"])  # a command without overrides


def test_every_model_command_takes_the_same_model_options():
    leaves = _leaf_parsers(build_parser())
    loading = {path for path, p in leaves.items() if _options(p) & MODEL_OPTIONS}
    assert loading == set(MODEL_COMMANDS)  # a command that loads a model takes all of them, or none
    for path in loading:
        assert MODEL_OPTIONS <= _options(leaves[path]), path


@pytest.mark.parametrize("path", sorted(MODEL_COMMANDS))
def test_model_options_parse_the_same_everywhere(path):
    args = build_parser().parse_args(MODEL_COMMANDS[path] + SHARED)
    assert (args.model, args.device, args.resolution, args.bf16, args.max_pixels) == ("zero", "cpu", [32, 48], "prior", 0)
    assert model_options(args) == {"resolution": (32, 48), "max_pixels": None, "bf16": "prior"}  # 0 = no pixel budget
    plain = build_parser().parse_args(MODEL_COMMANDS[path])
    assert plain.model is None and model_options(plain) == {} and plain.device == "cpu"


def test_model_options_describe_the_doduo_method():
    args = build_parser().parse_args(["eval", "articulation", "--methods", "oracle", "doduo", "dis",
                                      "--model", "runs/x.safetensors", "--bf16"])
    assert method_options(args, args.methods) == (["oracle", "runs/x.safetensors", "dis"],
                                                  {"runs/x.safetensors": {"bf16": "prior"}})
    plain = build_parser().parse_args(["eval", "manipulation"])
    assert method_options(plain, plain.methods) == (["doduo", "dinov2-softargmax", "dis"], {"doduo": {}})
    assert method_options(plain, ["oracle", "dis"]) == (["oracle", "dis"], {})


@pytest.mark.parametrize("words, mode, label", [(["--bf16"], "prior", "doduo (bf16)"),
                                               (["--bf16", "off"], False, "doduo (fp32)"),
                                               (["--bf16", "features"], "features", "doduo (bf16 features)"),
                                               (["--bf16", "auto"], "auto", "doduo (bf16 auto)")])
def test_bf16_takes_a_mode_and_names_the_row(words, mode, label):
    from doduo.eval.benchmarks import model_label

    opts = model_options(build_parser().parse_args(["match", "a.png", "b.png", "-o", "out"] + words))
    assert opts == {"bf16": mode} and model_label("doduo", opts) == label
    assert model_label("doduo", {}) == "doduo"  # not given: the model's own precision


@pytest.mark.parametrize("words, seek, label", [(["--mode-seeking", "off"], None, "doduo (mode seeking off)"),
                                               (["--mode-seeking", "3,5"], (3, 5), "doduo (mode seeking 3,5)")])
def test_mode_seeking_option_and_row_name(words, seek, label):
    from doduo.eval.benchmarks import model_label

    opts = model_options(build_parser().parse_args(["match", "a.png", "b.png", "-o", "out"] + words))
    assert opts == {"mode_seeking": seek} and model_label("doduo", opts) == label


@pytest.mark.parametrize("bad", ["6", "6,0", "a,b", "6,8,2"])
def test_a_bad_mode_seeking_is_one_line(bad, capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["match", "a.png", "b.png", "-o", "out", "--mode-seeking", bad])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err == (f"doduo match: error: argument --mode-seeking: expected R,S (radius and steps, integers >= 1, "
                   f"e.g. 6,8) or off, got {bad!r}")


def test_a_bad_bf16_mode_is_one_line(capsys):
    with pytest.raises(SystemExit):
        build_parser().parse_args(["match", "a.png", "b.png", "-o", "out", "--bf16", "half"])
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("doduo match: error: argument --bf16: invalid choice: 'half' (choose from ")
    assert all(m in err for m in ("off", "auto", "prior", "features", "all"))


def test_model_options_without_the_doduo_method_are_refused(tmp_path, capsys):
    rc = main(["eval", "flow", "--quick", "--only", "stress", "--methods", "zero", "--bf16", "--json", str(tmp_path / "r.json")])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err.startswith("doduo eval flow: error: ") and "add doduo to --methods" in err and "\n" not in err
    assert not (tmp_path / "r.json").exists()


def test_eval_flow_names_the_row_by_the_model_and_its_options(tmp_path, capsys):
    out = tmp_path / "r.json"
    base = ["eval", "flow", "--quick", "--only", "stress", "--json", str(out), "--quiet"]
    assert main(base + ["--methods", "dis", "doduo", "--model", "zero", "--resolution", "64", "64"]) == 0
    rows = json.loads(out.read_text())["models"]
    assert list(rows) == ["dis", "zero (64x64)"]
    assert rows["zero (64x64)"]["stress"]["nonrigid"]["epe"] > rows["dis"]["stress"]["nonrigid"]["epe"]
    capsys.readouterr()
    assert main(base + ["--methods", "zero", "doduo", "--model", "zero", "--max-pixels", "0"]) == 1
    assert "is also in --methods" in capsys.readouterr().err


@pytest.fixture()
def pair(tmp_path):
    img = data.astronaut()[100:228, 100:260]
    Image.fromarray(img).save(tmp_path / "a.png")
    Image.fromarray(np.roll(img, 5, axis=1)).save(tmp_path / "b.png")
    return tmp_path / "a.png", tmp_path / "b.png"


@pytest.mark.parametrize("extra, working", [
    (["--resolution", "32", "48"], [32, 48]),
    (["--max-pixels", "5000"], [63, 79]),  # 128 x 160 scaled into the 5000-pixel budget (4977 pixels)
    ([], [128, 160]),
])
def test_match_applies_the_model_options(tmp_path, pair, capsys, extra, working):
    assert main(["match", str(pair[0]), str(pair[1]), "-o", str(tmp_path / "o"), "--model", "zero", "--quiet"] + extra) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["model"] == "zero" and summary["working_size"] == working


def test_bf16_on_a_model_without_it_is_one_line(tmp_path, pair, capsys):
    rc = main(["match", str(pair[0]), str(pair[1]), "-o", str(tmp_path / "o"), "--model", "zero", "--bf16", "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err == "doduo match: error: model 'zero' has no bf16 mode; drop --bf16"
    assert not (tmp_path / "o").exists()


def test_mode_seeking_on_a_model_without_it_is_one_line(tmp_path, pair, capsys):
    rc = main(["match", str(pair[0]), str(pair[1]), "-o", str(tmp_path / "o"), "--model", "zero", "--mode-seeking", "2,2",
               "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err == "doduo match: error: model 'zero' is not a Doduo network; drop --mode-seeking"
    assert not (tmp_path / "o").exists()


def test_train_release_writes_the_run_weights(video, tmp_path, monkeypatch, capsys):
    run = _train(video, tmp_path / "run", steps=2)  # a tiny run folder (config.yaml, last.pt)
    # the CLI builds the run's network from its config; the tiny test backbone is not a registered one
    monkeypatch.setattr(train_release, "build_network", lambda cfg: (DoduoNet(TinyBackbone(), candidate_ratio=0.25), None))
    out = tmp_path / "released.safetensors"
    assert main(["train", "release", str(run), "-o", str(out), "--steps-before", "10"]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    last = torch.load(run / "last.pt", weights_only=True)["model"]
    released = load_file(out)
    assert released and all(torch.equal(v, last[k]) for k, v in released.items())
    _, meta = read_weights(out)
    assert (meta.trained_steps, meta.trained_steps_total) == (2, 12)


@pytest.mark.parametrize("argv, word, hint", [
    *[([f"train-{sub}"], f"train-{sub}", "under `doduo train`") for sub in ("cache", "plot", "export", "validate")],
    (["eval", "benchmarks", "--json", "r.json"], "benchmarks", "every benchmark under `doduo eval`"),
    (["articulation", "bench"], "bench", "every benchmark under `doduo eval`"),
    (["manipulate", "bench"], "manipulate", "every benchmark under `doduo eval`"),
    (["train", "configs/default.yaml"], "configs/default.yaml", "a config goes after run: doduo train run CONFIG"),
])
def test_a_gone_command_name_is_a_clear_usage_error(argv, word, hint, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    err = capsys.readouterr().err
    assert exc.value.code == 2 and f"invalid choice: '{word}'" in err and hint in err and "Traceback" not in err


def test_a_bad_option_choice_gets_no_command_hint(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["eval", "manipulation", "--rule", "nearest"])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "invalid choice: 'nearest'" in err and "doduo eval`" not in err

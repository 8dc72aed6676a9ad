"""benchmarks/ablations.py: every row resolves to a valid TrainConfig that differs from the paper row by
its switch only (compared field by field); nothing is trained here."""
from __future__ import annotations

import dataclasses
import json
import shlex

import pytest

from doduo.train import TrainConfig, load_config, save_config
from doduo.train.config import to_dict
from script_modules import ROOT, script_module

abl = script_module("benchmarks/ablations.py", "ablations_runner")

PHOTOS = ["/usr/share/backgrounds", "/usr/share/wallpapers"]
# what each row changes relative to the paper row (besides out_dir)
EXPECTED = {
    "paper": {},
    "no_visible_mask": {"loss.visible": "none"},
    "cycle_mask": {"loss.visible": "cycle"},
    "no_featuremetric": {"loss.featuremetric": 0.0},
    "no_photometric": {"loss.photometric": 0.0},
    "no_regularizer": {"loss.distance": 0.0},
    "smoothness": {"loss.distance": 0.0, "loss.smoothness": 1.0},
    "no_semantic_prior": {"model.semantic_prior": False},
    "synthetic": {"synthetic.ratio": 0.8, "synthetic.photo_dirs": PHOTOS},
}
TRAINED = [r for r in abl.ROWS if r.config is not None]


def settings(**kw) -> "abl.Settings":
    return abl.Settings(**{"steps": 37, "seed": 7, "init": abl.DEFAULT_INIT, "runs": "runs/ablations_test", **kw})


def flat(cfg: TrainConfig) -> dict:
    out = {}

    def walk(d, prefix=""):
        for k, v in d.items():
            if isinstance(v, dict):
                walk(v, f"{prefix}{k}.")
            else:
                out[prefix + k] = v
    walk(to_dict(cfg))
    return out


def test_rows_cover_table2_and_the_ablation_configs():
    files = {p.stem for p in (ROOT / "configs" / "ablations").glob("*.yaml")}
    assert files <= set(abl.ROW_NAMES)
    assert set(EXPECTED) == {r.name for r in TRAINED}
    assert abl.ROW_NAMES[0] == "paper"


@pytest.mark.parametrize("row", TRAINED, ids=[r.name for r in TRAINED])
def test_row_differs_from_paper_by_its_switch_only(row):
    s = settings()
    cfg = abl.resolve(row, s)
    assert isinstance(cfg, TrainConfig)
    base = flat(abl.resolve(abl.ROW_BY_NAME["paper"], s))
    got = flat(cfg)
    assert set(got) == set(base)
    diff = {k: got[k] for k in got if got[k] != base[k]}
    assert diff == {**EXPECTED[row.name], **({} if row.name == "paper" else {"out_dir": f"runs/ablations_test/{row.name}"})}
    # the shared budget and data of every row
    assert cfg.optim.steps == 37 and cfg.seed == 7 and cfg.model.init == abl.DEFAULT_INIT
    assert cfg.data.crops_per_frame == 0 and cfg.data.cache_dir is None and cfg.data.frame_stride == 1
    assert cfg.model.prior_bf16 is True and cfg.threads == 1 and cfg.device == "cpu"
    assert cfg.data.crop_size == [192, 256] and cfg.out_dir == f"runs/ablations_test/{row.name}"
    assert cfg.synthetic.ratio == (0.8 if row.name == "synthetic" else 0.0)


def test_paper_row_is_default_yaml_plus_the_shared_data_only():
    s = settings()
    ref = flat(load_config(ROOT / "configs" / "default.yaml"))
    got = flat(abl.resolve(abl.ROW_BY_NAME["paper"], s))
    diff = {k for k in got if got[k] != ref[k]}
    assert diff == {"data.crops_per_frame", "data.cache_dir", "model.prior_bf16", "data.frame_stride", "optim.steps",
                    "seed", "model.init", "device", "checkpoint_every", "out_dir", "progress"}


@pytest.mark.parametrize("row", TRAINED, ids=[r.name for r in TRAINED])
def test_train_command_resolves_to_the_same_config(row):
    s = settings(extra=["loss.legacy_warp=false"])
    cmd = abl.train_command(row, s, resume=True)
    assert cmd[-1] == "--resume"
    i = cmd.index("train")
    assert cmd[i + 1] == "run"
    from_cli = load_config(ROOT / cmd[i + 2], cmd[i + 3:-1])
    assert from_cli == abl.resolve(row, s)
    assert from_cli.loss.legacy_warp is False
    shlex.split(shlex.join(cmd))  # printable


def test_init_none_and_bad_override():
    cfg = abl.resolve(abl.ROW_BY_NAME["paper"], settings(init=None))
    assert cfg.model.init is None
    with pytest.raises(ValueError):
        abl.resolve(abl.ROW_BY_NAME["paper"], settings(extra=["loss.no_such_key=1"]))
    with pytest.raises(ValueError):
        abl.train_overrides(abl.ROW_BY_NAME["init"], settings())


def test_stale_run_folder_is_refused(tmp_path):
    s = settings(runs=str(tmp_path / "runs"))
    row = abl.ROW_BY_NAME["no_photometric"]
    other = dataclasses.replace(abl.resolve(row, s), optim=dataclasses.replace(abl.resolve(row, s).optim, steps=5))
    (tmp_path / "runs" / row.name).mkdir(parents=True)
    save_config(other, tmp_path / "runs" / row.name / "config.yaml")
    runner = abl.Runner(s, quick=True, out=tmp_path / "out", threads=1, command="test")
    with pytest.raises(RuntimeError, match="optim.steps"):
        runner.run_row(row)


def test_results_of_other_settings_are_dropped_and_table_renders(tmp_path):
    s = settings(runs=str(tmp_path / "runs"))
    runner = abl.Runner(s, quick=True, out=tmp_path, threads=1, command="python benchmarks/ablations.py --steps 37")
    metrics = {c[0]: 1.0 + i for i, c in enumerate(abl.COLUMNS)}
    for name in ("paper", "no_photometric"):
        runner.results["rows"][name] = {"label": name, "paper_row": True, "identity": runner._expected(abl.ROW_BY_NAME[name]),
                                        "metrics": metrics, "trained_steps": 37, "train_seconds": 1.0,
                                        "median_step_seconds": 0.5, "eval_wall_seconds": 2.0, "switch": "x",
                                        "train_command": "doduo train ..."}
    runner.save()
    doc = json.loads((tmp_path / "results.json").read_text())
    assert list(doc["rows"]) == ["paper", "no_photometric"] and doc["settings"]["steps"] == 37
    table = (tmp_path / "table.md").read_text()
    assert "| no_photometric: no_photometric | 1.00 | 2.00 | 3.00 | 4.00 | 5.00 | 0/5 | 37 |" in table
    assert abl.Runner(s, quick=True, out=tmp_path, threads=1, command="").results["rows"].keys() == {"paper", "no_photometric"}
    assert abl.Runner(settings(runs=str(tmp_path / "runs"), steps=38), quick=True, out=tmp_path, threads=1,
                      command="").results["rows"] == {}
    assert abl.Runner(s, quick=False, out=tmp_path, threads=1, command="").results["rows"] == {}


def test_locked_row_is_refused(tmp_path):
    import fcntl
    import os

    s = settings(runs=str(tmp_path / "runs"))
    row = abl.ROW_BY_NAME["paper"]
    (tmp_path / "runs" / row.name).mkdir(parents=True)
    fd = os.open(tmp_path / "runs" / row.name / abl.LOCK_NAME, os.O_RDWR | os.O_CREAT)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        with pytest.raises(RuntimeError, match="in use"):
            abl.Runner(s, quick=True, out=tmp_path / "out", threads=1, command="").run_row(row)
    finally:
        os.close(fd)

"""Run folders are never lost (issue 16): a new run refuses to replace an old one, a resume refuses a
changed config and never rewrites the record, an emptied checkpoint is not exported, a kill inside
the checkpoint write leaves a loadable run that resumes, stale temporaries are removed."""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from doduo.models.doduo_net import DoduoNet
from doduo.train import Trainer, load_config
from doduo.train.release import release_run
from doduo.train.resume_state import ResumeStateError
from doduo.train.run_folder import RunFolderError
from doduo.weights import WeightsError
from fakes import TinyBackbone

TESTS = Path(__file__).parent


@pytest.fixture(scope="module")
def video(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runvid")
    tex = cv2.GaussianBlur((np.random.default_rng(0).random((64, 128, 3)) * 255).astype(np.uint8), (5, 5), 1.5)
    vw = cv2.VideoWriter(str(root / "moving.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (80, 64))
    for i in range(24):
        vw.write(np.ascontiguousarray(tex[:, 2 * i:2 * i + 80]))
    vw.release()
    return root / "moving.avi"


def _overrides(video: Path, out: Path, steps: int = 2) -> list[str]:
    return [f"data.videos=[{video}]", "data.interval_frames=[2, 6]", "data.base_size=[64, 80]", "data.crop_size=[48, 64]",
            "data.segments=quadrants", "data.batch_size=2", "model.backbone=tiny", "model.candidate_ratio=0.25",
            f"optim.steps={steps}", "optim.warmup_steps=1", f"out_dir={out}", "seed=3", "amp=none", "threads=1",
            "log_every=1", "checkpoint_every=1", "progress=false"]


def _train(video: Path, out: Path, steps: int = 2, extra: tuple = (), **run) -> Path:
    cfg = load_config(None, _overrides(video, out, steps) + list(extra))
    bb = TinyBackbone()
    torch.manual_seed(cfg.seed)
    return Trainer(cfg, net=DoduoNet(bb, candidate_ratio=cfg.model.candidate_ratio), backbone=bb).run(**run)


def _files(run: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}


def _steps(run: Path) -> list[int]:
    with open(run / "metrics.csv") as fh:
        return [int(r["step"]) for r in csv.DictReader(fh)]


def test_run_folder_is_protected(tmp_path, video):
    run = tmp_path / "run"
    _train(video, run)
    before = _files(run)
    assert {"last.pt", "metrics.csv", "model.safetensors", "config.yaml"} <= set(before)
    with pytest.raises(RunFolderError, match="already holds a run.*--resume.*--overwrite"):
        _train(video, run)  # a fresh run over the old one
    with pytest.raises(RunFolderError, match=r"config differs.*optim.lr: 0.0002 -> 0.001"):
        _train(video, run, steps=3, extra=("optim.lr=1e-3",), resume=True)
    assert _files(run) == before  # nothing of the old run was touched
    (run / ".last.pt.tmp4242").write_bytes(b"half a checkpoint")  # what a kill leaves
    _train(video, run, steps=3, extra=("optim.lr=1e-3",), resume=True, allow_config_change=True)
    assert (run / "config.yaml").read_bytes() == before["config.yaml"]  # the record of steps 1-2 stays
    assert "lr: 0.001" in (run / "config.resume_step000002.yaml").read_text()
    assert _steps(run) == [1, 2, 3] and not (run / ".last.pt.tmp4242").exists()
    with pytest.raises(RunFolderError, match="config differs"):  # the newest record is the reference now
        _train(video, run, steps=3, resume=True)
    (run / "notes.txt").write_text("mine")
    _train(video, run, overwrite=True)
    assert _steps(run) == [1, 2] and not list(run.glob("config.resume_step*"))
    assert (run / "notes.txt").read_text() == "mine"  # only the run's own files were replaced


def test_emptied_checkpoint_is_not_exported(tmp_path, video):
    run = tmp_path / "run"
    _train(video, run)
    ckpt = torch.load(run / "last.pt", weights_only=True)
    torch.save({**ckpt, "model": {}}, run / "last.pt")
    with pytest.raises(WeightsError, match="does not fit the Doduo network: missing"):
        release_run(run, tmp_path / "out.safetensors", net=DoduoNet(TinyBackbone(), candidate_ratio=0.25))
    assert not (tmp_path / "out.safetensors").exists() and not (tmp_path / "out.json").exists()
    (run / "last.pt").write_bytes(b"\x80\x02garbage")
    with pytest.raises(ResumeStateError, match="cannot read the training checkpoint"):
        release_run(run, tmp_path / "out.safetensors", net=DoduoNet(TinyBackbone(), candidate_ratio=0.25))


KILLER = r'''
import os, signal, sys
import torch
sys.path.insert(0, {tests!r})
from fakes import TinyBackbone
from doduo.models.doduo_net import DoduoNet
from doduo.train import Trainer, load_config

kill_at = int(sys.argv[2])
real_replace, seen = os.replace, []


def replace(src, dst):  # a kill between the temporary write (complete) and the rename
    if os.path.basename(str(dst)) == "last.pt":
        seen.append(dst)
        if len(seen) == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
    real_replace(src, dst)


os.replace = replace
cfg = load_config(None, sys.argv[3:])
bb = TinyBackbone()
torch.manual_seed(cfg.seed)
Trainer(cfg, net=DoduoNet(bb, candidate_ratio=cfg.model.candidate_ratio), backbone=bb).run(resume=sys.argv[1] == "resume")
'''


def test_kill_inside_the_checkpoint_write_then_load_and_resume(tmp_path, video):
    script = tmp_path / "killer.py"
    script.write_text(KILLER.replace("{tests!r}", repr(str(TESTS))))
    run = tmp_path / "run"
    args = _overrides(video, run, steps=4)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    env.pop("WORLD_SIZE", None)
    killed = subprocess.run([sys.executable, str(script), "fresh", "3", *args], env=env, capture_output=True, text=True,
                            timeout=300)
    assert killed.returncode == -9, killed.stderr
    ckpt = torch.load(run / "last.pt", weights_only=True)  # the previous checkpoint, whole
    assert ckpt["step"] == 2 and len(list(run.glob(".last.pt.tmp*"))) == 1
    done = subprocess.run([sys.executable, str(script), "resume", "0", *args], env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    assert _steps(run) == [1, 2, 3, 4] and not list(run.glob(".*.tmp*"))
    assert torch.load(run / "last.pt", weights_only=True)["step"] == 4 and (run / "model.safetensors").is_file()


def test_resume_refuses_a_changed_teacher(tmp_path):
    """The teacher's sha256 is recorded when a distillation run starts; a resume with another file at that path is
    refused (its labels would come from another model), a changed ``model.init`` alone is not (it only seeds step 0)."""
    import hashlib
    import json

    from doduo.train.run_folder import INPUTS, check_run_folder, start_run_folder

    teacher, init = tmp_path / "teacher.safetensors", tmp_path / "init.safetensors"
    teacher.write_bytes(b"teacher weights")
    init.write_bytes(b"init weights")
    run = tmp_path / "run"
    cfg = load_config(None, [f"out_dir={run}", "loss.distill=1.0", f"loss.teacher={teacher}", f"model.init={init}"])
    start_run_folder(run, cfg, resume=False, overwrite=False, changes=[], step=0)
    record = json.loads((run / INPUTS).read_text())
    assert record["loss.teacher"] == {"path": str(teacher), "sha256": hashlib.sha256(b"teacher weights").hexdigest()}
    assert record["model.init"]["sha256"] == hashlib.sha256(b"init weights").hexdigest()
    assert check_run_folder(run, cfg, resume=True) == []
    init.write_bytes(b"other init")
    assert check_run_folder(run, cfg, resume=True) == []
    teacher.write_bytes(b"a retrained teacher")
    with pytest.raises(RunFolderError, match=r"--resume: the teacher .*teacher.safetensors is not the file the run "
                                             r"started with.*put that file back"):
        check_run_folder(run, cfg, resume=True)
    teacher.unlink()
    with pytest.raises(RunFolderError, match="now missing"):
        check_run_folder(run, cfg, resume=True)
    teacher.write_bytes(b"teacher weights")
    start_run_folder(run, cfg, resume=True, overwrite=False, changes=[], step=5)
    assert json.loads((run / INPUTS).read_text()) == record  # a resume never rewrites the fingerprints
    assert check_run_folder(run, load_config(None, [f"out_dir={run}", f"model.init={init}"]), resume=True,
                            allow_config_change=True)  # no teacher any more: a config change, not a teacher check

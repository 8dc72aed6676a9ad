"""Whole training runs in subprocesses (CPU, tiny sizes): kill-and-resume, and 2-process DDP with gloo.

The runs use the real DoduoNet with a tiny frozen stand-in backbone (a patch-8 convolution) on a
synthetic moving-texture video, so they are fast and need no downloaded weights.
"""
from __future__ import annotations

import csv
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
from safetensors.torch import load_file

SCRIPT = r'''
import sys
import torch
sys.path.insert(0, {tests!r})
from fakes import TinyBackbone
from doduo.models.doduo_net import DoduoNet
from doduo.train import Trainer, load_config


cfg = load_config(sys.argv[1], sys.argv[3:])
bb = TinyBackbone()
torch.manual_seed(cfg.seed)
net = DoduoNet(bb, candidate_ratio=cfg.model.candidate_ratio)
trainer = Trainer(cfg, net=net, backbone=bb)
trainer.run(resume=sys.argv[2] == "resume")
if trainer.info.size > 1:
    torch.save({k: v for k, v in net.state_dict().items()}, f"{cfg.out_dir}.rank{trainer.info.rank}.pt")
'''

CONFIG = """
data:
  videos: [{video}]
  interval_frames: [2, 6]
  base_size: [64, 80]
  crop_size: [48, 64]
  segments: {segments}
  batch_size: 2
  num_workers: {workers}
model:
  backbone: tiny
  candidate_ratio: 0.25
optim:
  steps: {steps}
  warmup_steps: 2
out_dir: {out}
seed: 7
amp: none
threads: 1
checkpoint_every: 2
log_every: 1
progress: false
"""


@pytest.fixture(scope="module")
def workdir(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("runs")
    rng = np.random.default_rng(0)
    tex = (rng.random((64, 80 + 48, 3)) * 255).astype(np.uint8)
    tex = cv2.GaussianBlur(tex, (5, 5), 1.5)
    vw = cv2.VideoWriter(str(root / "moving.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (80, 64))
    for i in range(24):
        vw.write(tex[:, 2 * i:2 * i + 80])
    vw.release()
    (root / "train.py").write_text(SCRIPT.replace("{tests!r}", repr(str(Path(__file__).parent))))
    return root


def _config(root: Path, name: str, steps: int = 8, segments: str = "quadrants", workers: int = 0) -> Path:
    path = root / f"{name}.yaml"
    path.write_text(CONFIG.format(video=root / "moving.avi", segments=segments, steps=steps, out=root / name,
                                  workers=workers))
    return path


def _env() -> dict:
    env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONUNBUFFERED="1")
    env.pop("WORLD_SIZE", None)
    return env


def _run(root: Path, cfg: Path, mode: str = "fresh") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(root / "train.py"), str(cfg), mode], env=_env(), capture_output=True,
                          text=True, timeout=300)


def _start(root: Path, cfg: Path, mode: str = "fresh") -> subprocess.Popen:
    return subprocess.Popen([sys.executable, str(root / "train.py"), str(cfg), mode], env=_env(),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True)


def _wait_for_step(run: Path, step: int, proc: subprocess.Popen, timeout: float = 240) -> None:
    """Wait until the metrics log shows ``step`` (the process is then in the middle of the run)."""
    end = time.time() + timeout
    while time.time() < end:
        log = run / "metrics.csv"
        if log.is_file() and any(r and r[0] == str(step) for r in csv.reader(log.open())):
            return
        if proc.poll() is not None:
            raise AssertionError(f"training ended early: {proc.stdout.read()}")
        time.sleep(0.05)
    raise AssertionError("timed out waiting for the run")


def _steps(run: Path) -> list[int]:
    with open(run / "metrics.csv") as fh:
        return [int(r["step"]) for r in csv.DictReader(fh)]


def _weights(run: Path) -> dict:
    return load_file(run / "model.safetensors")


def test_kill_and_resume_matches_uninterrupted(workdir):
    ref = _run(workdir, _config(workdir, "straight"))
    assert ref.returncode == 0, ref.stderr
    cfg = _config(workdir, "killed", workers=1)
    run = workdir / "killed"
    # 1) Ctrl-C (SIGINT to the whole process group, data worker included) mid-run: the current step
    #    finishes, a checkpoint is written, the process exits cleanly
    proc = _start(workdir, cfg)
    _wait_for_step(run, 3, proc)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(timeout=120) == 0, proc.stdout.read()
    step_after_term = torch.load(run / "last.pt", weights_only=True)["step"]
    assert 3 <= step_after_term < 8 and not (run / "model.safetensors").exists()
    # 2) resume, SIGTERM to the trainer alone, resume again, then SIGKILL (no chance to save): the last
    #    periodic checkpoint is the restart point
    proc = _start(workdir, cfg, "resume")
    _wait_for_step(run, step_after_term + 1, proc)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 0, proc.stdout.read()
    step_after_term = torch.load(run / "last.pt", weights_only=True)["step"]
    proc = _start(workdir, cfg, "resume")
    _wait_for_step(run, min(step_after_term + 2, 7), proc)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait(timeout=60)
    assert not list(run.glob(".last.pt.tmp*")) or (run / "last.pt").is_file()
    # 3) resume to the end
    done = _run(workdir, cfg, "resume")
    assert done.returncode == 0, done.stderr
    assert _steps(run) == list(range(1, 9))  # no step lost, none logged twice
    a, b = _weights(workdir / "straight"), _weights(run)
    assert a.keys() == b.keys()
    for k in a:
        assert torch.allclose(a[k], b[k], rtol=1e-5, atol=1e-6), k
    assert any(not torch.equal(v, torch.zeros_like(v)) for v in a.values())


@pytest.mark.skipif(shutil.which("torchrun") is None and not (Path(sys.executable).parent / "torchrun").exists(),
                    reason="torchrun not installed")
def test_ddp_two_processes_identical_weights(workdir):
    cfg = _config(workdir, "ddp", steps=4, segments="kmeans")
    torchrun = shutil.which("torchrun") or str(Path(sys.executable).parent / "torchrun")
    res = subprocess.run([torchrun, "--standalone", "--nproc_per_node=2", str(workdir / "train.py"), str(cfg), "fresh"],
                         env=_env(), capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stdout + res.stderr
    w0 = torch.load(f"{workdir / 'ddp'}.rank0.pt", weights_only=True)
    w1 = torch.load(f"{workdir / 'ddp'}.rank1.pt", weights_only=True)
    assert w0.keys() == w1.keys()
    for k in w0:
        assert torch.equal(w0[k], w1[k]), k
    from doduo.models.doduo_net import DoduoNet

    torch.manual_seed(7)
    init = DoduoNet(None).state_dict()
    exported = _weights(workdir / "ddp")
    assert all(torch.equal(exported[k], w0[k]) for k in exported)
    assert any(not torch.equal(init[k], w0[k]) for k in init)  # the ranks trained, identically
    files = {p.name for p in (workdir / "ddp").iterdir()} - {"tb"}
    assert files == {"config.yaml", "inputs.json", "last.pt", "metrics.csv", "model.json", "model.safetensors"}
    assert _steps(workdir / "ddp") == [1, 2, 3, 4]  # one log row per step: only rank 0 logs

"""A real training run mixing synthetic exact-flow batches with video batches (tiny sizes), on the CPU
and, where a GPU exists, on CUDA with fp16 autocast + GradScaler (skipped without one)."""
from __future__ import annotations

import csv
import math

import cv2
import numpy as np
import pytest
import torch
from doduo.models.doduo_net import DoduoNet
from doduo.pretrained import bundled_weights
from doduo.train import Trainer, load_config
from fakes import TinyBackbone


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("mixed")
    rng = np.random.default_rng(0)
    photos = root / "photos"
    photos.mkdir()
    for i in range(6):
        tex = cv2.resize((rng.random((40, 50, 3)) * 255).astype(np.uint8), (400, 320), interpolation=cv2.INTER_CUBIC)
        cv2.imwrite(str(photos / f"p{i}.png"), tex)
    tex = cv2.GaussianBlur((rng.random((64, 128, 3)) * 255).astype(np.uint8), (5, 5), 1.5)
    vw = cv2.VideoWriter(str(root / "moving.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (80, 64))
    for i in range(24):
        vw.write(tex[:, 2 * i:2 * i + 80])
    vw.release()
    return root


def _run(root, name: str, device: str, amp: str, steps: int = 6, extra: tuple = ()):
    cfg = load_config(None, [
        f"data.videos=[{root / 'moving.avi'}]", "data.interval_frames=[2, 6]", "data.base_size=[64, 80]",
        "data.crop_size=[48, 64]", "data.segments=quadrants", "data.batch_size=2", "model.backbone=tiny",
        "model.candidate_ratio=0.25", f"optim.steps={steps}", "optim.warmup_steps=1", f"out_dir={root / name}",
        "seed=3", f"amp={amp}", f"device={device}", "threads=1", "log_every=1", "progress=false",
        "synthetic.ratio=0.5", f"synthetic.photo_dirs=[{root / 'photos'}]", "synthetic.holdout_every=0",
        "snapshot_every=3", *extra,
    ])
    bb = TinyBackbone()
    torch.manual_seed(cfg.seed)
    net = DoduoNet(bb, candidate_ratio=cfg.model.candidate_ratio)
    before = {k: v.clone() for k, v in net.unimatch.state_dict().items()}
    Trainer(cfg, net=net, backbone=bb).run()
    with open(root / name / "metrics.csv") as fh:
        rows = list(csv.DictReader(fh))
    return rows, before, net


def _check(rows, before, net, root, name):
    kinds = [float(r["synthetic"]) for r in rows]
    assert len(rows) == 6 and set(kinds) == {0.0, 1.0}  # both kinds of batch were trained on
    for r in rows:
        assert math.isfinite(float(r["loss"]))
        if float(r["synthetic"]) == 1.0:  # supervised terms present, the paper's absent (empty cells)
            assert math.isfinite(float(r["flow_epe"])) and float(r["flow_epe"]) > 0 and r["photometric"] == ""
        else:
            assert math.isfinite(float(r["photometric"])) and r["flow_epe"] == ""
    after = net.unimatch.state_dict()
    assert any(not torch.equal(before[k], after[k].cpu()) for k in before)  # the network learned
    snaps = sorted(p.name for p in (root / name / "snapshots").glob("*.safetensors"))
    assert snaps == ["step_000003.safetensors", "step_000006.safetensors"]


def test_mixed_run_on_cpu(data):
    rows, before, net = _run(data, "cpu", "cpu", "bf16")
    _check(rows, before, net, data, "cpu")


def test_mixed_run_with_moving_regions(data):
    rows, before, net = _run(data, "motion", "cpu", "none", extra=("loss.visible=topk+motion", "data.segments=kmeans"))
    _check(rows, before, net, data, "motion")


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU on this machine")
def test_mixed_run_on_cuda_fp16(data):
    rows, before, net = _run(data, "cuda", "cuda", "fp16")
    _check(rows, before, net, data, "cuda")
    assert next(net.parameters()).is_cuda


@pytest.mark.skipif(not torch.cuda.is_available(), reason="no CUDA GPU on this machine")
def test_cuda_network_matches_cpu():
    bb = TinyBackbone()
    torch.manual_seed(0)
    net = DoduoNet(bb, candidate_ratio=0.25).eval()
    x, y = torch.randn(1, 3, 64, 96), torch.randn(1, 3, 64, 96)
    with torch.no_grad():
        ref = net(x, y).flow
        gpu = net.cuda()(x.cuda(), y.cuda()).flow.cpu()
    assert (gpu - ref).abs().max() < 1e-2


def test_export_a_snapshot_with_the_steps_before_it(data, tmp_path):
    from safetensors.torch import load_file

    from doduo.train.release import release_run
    from doduo.weights import read_weights

    run = data / "cpu"
    if not (run / "snapshots" / "step_000003.safetensors").is_file():
        _run(data, "cpu", "cpu", "bf16")
    out = tmp_path / "exported.safetensors"
    net = DoduoNet(TinyBackbone(), candidate_ratio=0.25)
    release_run(run, out, snapshot=run / "snapshots" / "step_000003.safetensors", steps_before=100, net=net)
    sd, meta = read_weights(out)
    assert meta.trained_steps == 3 and meta.trained_steps_total == 103
    snap = load_file(run / "snapshots" / "step_000003.safetensors")
    assert all(torch.equal(v, snap[k]) for k, v in load_file(out).items())


def test_mixed_run_with_distillation(data):
    """``loss.distill``: real video batches also learn the teacher's consistent flow (the shipped weights,
    refined); the term is logged on real batches only, with the share of labelled pixels."""
    bundled = bundled_weights()
    rows, before, net = _run(data, "distill", "cpu", "none", extra=("loss.distill=1.0", f"loss.teacher={bundled}"))
    _check(rows, before, net, data, "distill")
    real = [r for r in rows if float(r["synthetic"]) == 0.0]
    assert real and all(math.isfinite(float(r["distill_loss"])) and float(r["distill_loss"]) > 0 for r in real)
    assert all(0.0 < float(r["distill_labelled"]) <= 1.0 for r in real)  # share of labelled pixels (tiny crops of a blurred texture: 18-62 %)
    assert all(r["distill_loss"] == "" for r in rows if float(r["synthetic"]) == 1.0)


def test_mixed_run_with_surface_balance(data):
    """``loss.surface_balance``: synthetic batches weigh each surface equally (small layers included)."""
    rows, before, net = _run(data, "balance", "cpu", "none", extra=("loss.surface_balance=1.0", "synthetic.small_layers=1.0"))
    _check(rows, before, net, data, "balance")

"""Exported weights load with doduo.load and reproduce the trained network; plots; segment filtering."""
from __future__ import annotations

import json

import torch

import doduo
from doduo.models.doduo_net import DoduoNet
from doduo.train.config import load_config
from doduo.train.release import save_trained_weights
from doduo.train.run_log import MetricsLog, plot_losses, read_metrics


def test_export_roundtrip(tmp_path):
    torch.manual_seed(0)
    net = DoduoNet(None).eval()
    cfg = load_config(None, ["model.semantic_prior=false", "data.crop_size=[32,48]"])
    path = save_trained_weights(net, cfg, 123, tmp_path / "m.safetensors")
    side = json.loads(path.with_suffix(".json").read_text())
    assert side["prior"] is None and side["candidate_ratio"] == 0.01 and side["trained_steps"] == 123
    assert side["train_config"]["model"]["semantic_prior"] is False
    model = doduo.load(str(path))
    loaded = model.net.state_dict()
    for k, v in net.state_dict().items():
        assert torch.equal(loaded[k], v), k
    x = torch.rand(1, 3, 32, 48)
    y = torch.roll(x, 3, dims=-1)
    with torch.no_grad():
        want = net(doduo.io.normalize(x), doduo.io.normalize(y)).flow
    got = model.flow(x, y)
    assert torch.allclose(got, want, atol=1e-4)


def test_metrics_log_resume_truncates_and_plots(tmp_path):
    log = MetricsLog(tmp_path, tensorboard=False)
    for s in range(1, 7):
        log.log({"step": s, "loss": 1.0 / s, "photometric": 0.5})
    log.truncate_after(4)
    log = MetricsLog(tmp_path, tensorboard=False)  # a resumed run appends after the checkpoint
    log.log({"step": 5, "loss": 0.3, "photometric": 0.4})
    m = read_metrics(tmp_path / "metrics.csv")
    assert m["step"] == [1, 2, 3, 4, 5] and m["loss"][-1] == 0.3
    out = plot_losses([tmp_path / "metrics.csv"], tmp_path / "curves.png", keys=("loss", "photometric"))
    assert out.stat().st_size > 1000

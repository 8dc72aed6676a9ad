"""Every Table 2 ablation config trains (one step, tiny sizes) through the real trainer."""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from fakes import TinyBackbone

from doduo.models.doduo_net import DoduoNet
from doduo.train import Trainer, load_config
from doduo.train.media import VideoClip

CONFIGS = sorted((Path(__file__).parents[1] / "configs" / "ablations").glob("*.yaml"))


@pytest.fixture(scope="module")
def clip(tmp_path_factory) -> VideoClip:
    path = tmp_path_factory.mktemp("abl") / "v.avi"
    rng = np.random.default_rng(1)
    tex = cv2.GaussianBlur((rng.random((48, 120, 3)) * 255).astype(np.uint8), (5, 5), 1.0)
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (64, 48))
    for i in range(12):
        vw.write(tex[:, 3 * i:3 * i + 64])
    vw.release()
    return VideoClip(path)


def test_all_table2_rows_have_a_config():
    assert {p.stem for p in CONFIGS} == {"no_visible_mask", "cycle_mask", "no_featuremetric", "no_photometric",
                                         "no_regularizer", "smoothness", "no_semantic_prior"}


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_ablation_trains_one_step(path, clip, tmp_path):
    cfg = load_config(path, [f"out_dir={tmp_path / 'run'}", "data.videos=[]", "data.frame_dirs=[]",
                             "data.interval_frames=[2,4]", "data.base_size=[48,64]", "data.crop_size=[32,48]",
                             "data.crops_per_frame=0", "data.cache_dir=null", "data.num_workers=0",
                             "model.candidate_ratio=0.3", "optim.steps=2", "optim.warmup_steps=1", "amp=none",
                             "progress=false", "log_every=1", "threads=1"])
    bb = TinyBackbone()
    torch.manual_seed(0)
    net = DoduoNet(bb if cfg.model.semantic_prior else None, candidate_ratio=cfg.model.candidate_ratio)
    before = {k: v.clone() for k, v in net.unimatch.state_dict().items()}
    Trainer(cfg, net=net, backbone=bb, clips=[clip]).run()
    rows = (tmp_path / "run" / "metrics.csv").read_text().splitlines()
    assert len(rows) == 3 and "nan" not in rows[-1].lower()
    assert any(not torch.equal(before[k], v) for k, v in net.unimatch.state_dict().items())
    assert (tmp_path / "run" / "model.safetensors").is_file()

"""benchmarks/training/cost_scale/select_cost_scale.py: its cost-scale wrapper and a smoke run."""
from __future__ import annotations

import json

import numpy as np
import torch
from script_modules import run, script_module

import doduo


def test_cost_scale_wrapper_is_the_network_at_one_and_sharper_above():
    """k = 1 reproduces the network's flow exactly; k = 4 sharpens its matching (higher peak probability)."""
    mod = script_module("benchmarks/training/cost_scale/select_cost_scale.py", "select_cost_scale")
    rng = np.random.default_rng(0)
    a = (rng.random((64, 96, 3)) * 255).astype(np.uint8)
    b = np.roll(a, 8, axis=1)
    plain, one, four = (doduo.load("doduo", refine=None) for _ in range(3))
    mod.scaled_matching(one.net, 1.0)
    mod.scaled_matching(four.net, 4.0)
    p, o, f = plain.predict(a, b), one.predict(a, b), four.predict(a, b)
    assert torch.equal(p.flow, o.flow)
    assert not torch.equal(p.flow, f.flow)
    torch.manual_seed(0)
    x, y = torch.randn(1, 3, 64, 96), torch.randn(1, 3, 64, 96)
    with torch.no_grad():
        probe = [float(m.net(x, y).prob_max.mean()) for m in (plain, four)]
    assert probe[1] > probe[0]
    mod.scaled_matching(four.net, 1.0)  # the script reuses one model: a new k replaces the last, it does not stack
    assert torch.equal(four.predict(a, b).flow, p.flow)


def test_cost_scale_script_runs(tmp_path):
    run("benchmarks/training/cost_scale/select_cost_scale.py", "--scales", "1", "2", "--selection-pairs", "2",
        "--size", "64", "96", "--json", str(tmp_path / "sel.json"))
    sel = json.loads((tmp_path / "sel.json").read_text())
    assert list(sel) == ["1.0", "2.0"] and all(v["score"] > 0 for v in sel.values())

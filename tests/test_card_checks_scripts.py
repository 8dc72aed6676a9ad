"""The model card's sanity checks as a script (benchmarks/training/card_checks.py) and the updater scripts judged by
them: the diagnostic near zero motion and the gate's selection."""
from __future__ import annotations

import json

import pytest
from script_modules import run, script_module

import doduo
from doduo.pretrained import bundled_weights


@pytest.mark.slow  # the checks of tests/test_default_model.py again, through the script (about a minute)
def test_card_checks_measure_the_shipped_figures(tmp_path):
    from test_default_model import IDENTITY_MEAN, SHIFT_WITHIN_1

    res = run("benchmarks/training/card_checks.py", "--json", str(tmp_path / "c.json"), "--require")
    (r,) = json.loads((tmp_path / "c.json").read_text()).values()
    assert r["fails"] == [] and "passes the model card's sanity checks" in res.stdout
    assert abs(r["network_alone"]["identity_mean_px"] - IDENTITY_MEAN) < 0.02
    assert abs(r["network_alone"]["shift_within_1_worst"] - SHIFT_WITHIN_1) < 0.01
    assert r["as_shipped"]["identity_within_1"] >= 0.95 and r["as_shipped"]["static_drift_max_px"] < 2.0


def test_card_checks_name_each_broken_bound():
    cc = script_module("benchmarks/training/card_checks.py", "card_checks")
    net = {"identity_mean_px": 1.5, "identity_within_1": 0.5, "shift_within_1_worst": 0.45, "static_drift_max_px": 1.3,
           "motorcycle_160_epe_px": 9.6}
    ship = {"identity_mean_px": 0.0, "identity_within_1": 1.0, "shift_within_1_worst": 0.99, "static_drift_max_px": 0.05,
            "motorcycle_160_epe_px": 3.7}
    assert cc.failures({"network_alone": net, "as_shipped": ship}) == []
    broken = cc.failures({"network_alone": {**net, "identity_mean_px": 2.051, "static_drift_max_px": 2.87},
                          "as_shipped": {**ship, "shift_within_1_worst": 0.5}})
    assert len(broken) == 3 and "identical pair mean" in broken[0] and "2.051" in broken[0]
    assert "static drift" in broken[1] and broken[2].startswith("as shipped: 8-px shift")


def test_near_zero_runs(tmp_path):
    from test_default_model import IDENTITY_MEAN

    run("benchmarks/training/default_updater_still/near_zero.py", str(bundled_weights()), "--json", str(tmp_path / "z.json"))
    (r,) = json.loads((tmp_path / "z.json").read_text()).values()
    assert set(r) == {"identical", "gain 0.85", "noise 4", "blur 3x3"}
    assert all(v["with_updater"] == v["without_updater"] for v in r.values())  # the shipped network has no updater
    assert abs(r["identical"]["without_updater"]["mean_px"] - IDENTITY_MEAN) < 0.02


@pytest.mark.slow  # about a minute: the model card's checks (card_checks.py) once more, and two models loaded
def test_select_updater_gate_runs(tmp_path):
    """The shipped network given an untrained updater (the identity: its last layer is zero) scores as the shipped
    network at any gate; weights without an updater are refused."""
    from doduo.models.updater import LocalUpdater
    from doduo.weights import read_weights, write_weights
    from test_default_model import IDENTITY_MEAN

    sd, meta = read_weights(bundled_weights())
    weights = tmp_path / "identity_updater.safetensors"
    write_weights(weights, {**sd, **{f"updater.{k}": v for k, v in LocalUpdater().state_dict().items()}},
                  meta.replace(updater="local"))
    out = tmp_path / "g.json"
    run("benchmarks/training/updater_gate/select_updater_gate.py", str(weights), "--gates", "0.5", "--reference",
        "benchmarks/training/mode_seeking/scores_6_8.json", "--selection-pairs", "2", "--pairs", "1",
        "--small-object-pairs", "1", "--json", str(out))
    r = json.loads(out.read_text())["candidates"][f"{weights} gate 0.5"]
    assert r["min_update"] == 0.5 and r["fails"] == []
    assert abs(r["card_checks"]["network_alone"]["identity_mean_px"] - IDENTITY_MEAN) < 0.02
    gate = script_module("benchmarks/training/updater_gate/select_updater_gate.py", "select_updater_gate")
    with pytest.raises(ValueError, match="no learned local update"):
        gate.gated(doduo.load(bundled_weights(), refine=None), 0.5)
    with pytest.raises(ValueError, match="a gate is a length"):
        gate.gated(doduo.load(weights, refine=None), -0.5)

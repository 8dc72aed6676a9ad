"""benchmarks/performance/bf16_features.py: its smoke run on the benchmarks and its track comparison."""
from __future__ import annotations

import json

import pytest

from script_modules import VTEST, run


def test_bf16_features_runs(tmp_path):
    from doduo.precision import native_bf16

    mode = "features" if native_bf16("cpu") else "off"  # the default's own mode here (emulated bf16 is slow)
    run("benchmarks/performance/bf16_features.py", "--quick", "--modes", mode, "--threads", "1",
        "--json", str(tmp_path / "r.json"))
    r = json.loads((tmp_path / "r.json").read_text())
    f = r["modes"][mode]
    assert r["quick"] and set(f) >= {"castle", "motorcycle", "stress", "rotation", "selection", "small_objects"}
    assert 0 < f["selection"]["score"] < 20 and f["motorcycle"]["epe"] < 8 and f["castle"]["delta_avg"] > 0.3


@pytest.mark.skipif(not VTEST.is_file(), reason="needs opencv-doc's vtest.avi (scripts/setup.sh installs it)")
def test_bf16_features_compares_tracks(tmp_path):
    run("benchmarks/performance/bf16_features.py", "--tracks", str(VTEST), "--modes", "off", "--threads", "1",
        "--json", str(tmp_path / "r.json"))
    t = json.loads((tmp_path / "r.json").read_text())["tracks"]["off"]
    assert t == {"beyond_1px": 0.0, "max_px": 0.0, "same_visibility": 1.0, "points": 2400}  # against itself

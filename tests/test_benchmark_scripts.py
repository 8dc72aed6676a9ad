"""Every benchmark script that the default model feeds runs, at a tiny size: a change of the default
(e.g. its refinement stage) cannot break one silently."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
VTEST = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")


def run(script: str, *args: str, timeout: int = 600) -> subprocess.CompletedProcess:
    out = subprocess.run([sys.executable, str(ROOT / script), *args], capture_output=True, text=True, cwd=ROOT,
                         timeout=timeout, env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert out.returncode == 0, out.stderr[-3000:]
    return out


def test_bench_speed_runs_and_reports_ratios(tmp_path):
    out = tmp_path / "speed.json"
    res = run("benchmarks/performance/bench_speed.py", "--sizes", "64x96", "--rounds", "1", "--threads", "1",
              "--contenders", "default", "dis", "--json", str(out))
    report = json.loads(out.read_text())
    kinds = {r["kind"]: r for r in report["results"]}
    assert set(kinds) == {"default", "dis"} and all(r["seconds"] > 0 and r["peak_rss_mb"] > 0 for r in kinds.values())
    ratio = kinds["default"]["seconds"] / kinds["dis"]["seconds"]
    assert f"{ratio:.1f}×" in res.stdout and "| 64x96 |" in out.with_suffix(".md").read_text()


@pytest.mark.slow  # about a minute: it decodes the whole clip
@pytest.mark.skipif(not VTEST.is_file(), reason="needs opencv-doc's vtest.avi (scripts/setup.sh installs it)")
def test_segment_coverage_runs(tmp_path):
    run("benchmarks/segment_coverage/segment_coverage.py", "--pairs", "1", "--other-pairs", "0", "--out", str(tmp_path / "r"))
    assert json.loads((tmp_path / "r.json").read_text())["vtest"]


def test_confidence_calibrate_and_evaluate_run(tmp_path):
    """Fit the generic calibration on the 192x256 selection set (not the shipped files) and score DIS on Motorcycle."""
    from doduo.confidence import GENERIC_CUES, Calibration, shipped_calibration

    run("benchmarks/confidence/calibrate.py", "--models", "generic", "--sizes", "--out", str(tmp_path), "--threads", "1")
    cal = Calibration.from_json((tmp_path / "generic.json").read_text())
    assert cal.cues == GENERIC_CUES and "selection" in cal.fitted_on and cal != shipped_calibration("generic")
    assert cal.weights[0] < 0  # a longer round trip, less confidence
    run("benchmarks/confidence/evaluate.py", "--models", "dis", "--sets", "motorcycle", "--out", str(tmp_path / "ev"),
        "--threads", "1")
    r = json.loads((tmp_path / "ev.json").read_text())["sets"]["motorcycle"]["dis"]
    assert r["points"] > 300_000 and 0.5 < r["auroc"] <= 1 and "| motorcycle | dis |" in (tmp_path / "ev.md").read_text()


def test_confidence_scores_are_what_they_say():
    sys.path.insert(0, str(ROOT / "benchmarks" / "confidence"))
    try:
        from evaluate import scores
    finally:
        sys.path.pop(0)
    import numpy as np

    err = np.array([0.5, 1.0, 3.0, 9.0, 20.0, 0.2])
    vis = np.array([True, True, True, True, True, False])
    conf = np.array([0.95, 0.92, 0.5, 0.1, 0.05, 0.3])
    r = scores({"err": err, "visible": vis, "conf": conf, "call": vis.copy(), "fb_call": np.ones(6, bool), "peak": None})
    assert r["auroc"] == 1.0 and r["share_09"] == pytest.approx(2 / 6) and r["right_09"] == 1.0  # ranked perfectly
    assert r["right"] == pytest.approx(2 / 6) and r["occluded"] == pytest.approx(1 / 6)
    assert r["visible_accuracy"] == 1.0 and r["occluded_recall"] == 1.0
    assert r["balanced_accuracy_call"] == 1.0 and r["balanced_accuracy_fb_call"] == 0.5  # all called visible: half
    assert r["brier"] == pytest.approx(np.mean((conf - np.array([1, 1, 0, 0, 0, 0])) ** 2))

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

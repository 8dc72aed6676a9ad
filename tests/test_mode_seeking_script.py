"""benchmarks/training/mode_seeking/select_mode_seeking.py and score.py's --mode-seeking and --reference: smoke runs."""
from __future__ import annotations

import json

from script_modules import run

from doduo.pretrained import bundled_weights

BUNDLED = bundled_weights()  # the shipped network's file, named in score.py's candidate keys


def test_mode_seeking_scripts_run(tmp_path):
    """select_mode_seeking.py scores its candidates (the paper's flow first); score.py reuses an earlier reference and
    names the mode-seeking candidate."""
    run("benchmarks/training/mode_seeking/select_mode_seeking.py", "--candidates", "--selection-pairs", "2",
        "--size", "64", "96", "--json", str(tmp_path / "sel.json"))
    sel = json.loads((tmp_path / "sel.json").read_text())
    assert list(sel) == ["(3, 3, 'candidates')", "(3, 8, 'candidates')", "(6, 3, 'candidates')", "(6, 8, 'candidates')"]
    assert all(v["score"] > 0 for v in sel.values())
    run("benchmarks/training/mode_seeking/select_mode_seeking.py", "--plain", "--weights", str(BUNDLED),
        "--selection-pairs", "2", "--size", "64", "96", "--json", str(tmp_path / "plain.json"))
    assert list(json.loads((tmp_path / "plain.json").read_text())) == ["None"]  # the paper's flow only
    common = ("--pairs", "1", "--selection-pairs", "2", "--size", "64", "96", "--small-object-pairs", "1")
    run("benchmarks/training/default_rotation/score.py", *common, "--json", str(tmp_path / "ref.json"))
    run("benchmarks/training/default_rotation/score.py", str(BUNDLED), *common, "--reference", str(tmp_path / "ref.json"),
        "--mode-seeking", "2", "2", "candidates", "--rule", "network", "--json", str(tmp_path / "ms.json"))
    ref, r = json.loads((tmp_path / "ref.json").read_text()), json.loads((tmp_path / "ms.json").read_text())
    assert r["candidates"]["shipped"]["as_shipped"] == ref["candidates"]["shipped"]["as_shipped"]
    cand = r["candidates"][f"{BUNDLED} + mode seeking 2,2 on the candidates"]
    assert cand["mode_seeking"] == [2, 2, "candidates"]

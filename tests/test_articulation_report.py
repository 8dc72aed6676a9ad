"""Benchmark reports: engine and settings recorded, one method re-measured and merged into an old report."""
from __future__ import annotations

import pytest

pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
from doduo.articulation.report import header, make_report, merge_reports  # noqa: E402

SETTINGS = {"n": 30, "seed": 0, "size": 256, "joint": "known", "auto_mask": False, "stride": 2, "threshold": 0.03}


def _report(methods, **changes):
    return make_report({m: {"revolute": {"angle": float(i)}} for i, m in enumerate(methods)},
                       {m: [{"kind": "cabinet"}] for m in methods}, {**SETTINGS, **changes})


def test_report_names_engine_settings_and_weights():
    r = _report(["oracle", "doduo"])
    assert r["engine"]["engine"].startswith("MuJoCo ") and r["settings"] == SETTINGS
    assert list(r["weights"]) == ["doduo"] and len(r["weights"]["doduo"]["sha256"]) == 64
    line = header(r)
    assert line.startswith(f"Scenes: {r['engine']['engine']}") and "30 pairs, seed 0, 256 x 256 px" in line
    with pytest.raises(ValueError, match="lack threshold"):
        make_report({}, {}, {k: v for k, v in SETTINGS.items() if k != "threshold"})


def test_merge_replaces_rerun_methods_in_place_and_appends_new_ones():
    old, new = _report(["oracle", "doduo", "dis"]), _report(["doduo", "zero"])
    new["summaries"]["doduo"] = {"revolute": {"angle": 99.0}}
    merged = merge_reports(old, new)
    assert list(merged["summaries"]) == ["oracle", "doduo", "dis", "zero"]
    assert merged["summaries"]["doduo"]["revolute"]["angle"] == 99.0
    assert merged["summaries"]["oracle"] == old["summaries"]["oracle"]
    twice = merge_reports(merged, new)
    assert len(twice["args"]["merged"]) == 2


def test_merge_refuses_other_settings_or_engine():
    old = _report(["oracle"])
    with pytest.raises(ValueError, match="seed 0 vs 1"):
        merge_reports(old, _report(["doduo"], seed=1))
    other = _report(["doduo"])
    other["engine"] = {"engine": "MuJoCo 0.0", "gl_backend": "egl"}
    with pytest.raises(ValueError, match="rendered by"):
        merge_reports(old, other)
    with pytest.raises(ValueError, match="no 'settings'"):
        merge_reports({"summaries": {}, "rows": {}}, old)

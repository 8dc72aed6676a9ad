"""Every benchmark script under benchmarks/ runs, at a tiny size, or is listed in EXEMPT with the reason: a change
of the default (e.g. its refinement stage) or of a library function a script calls cannot break one silently.

``test_every_script_is_run_or_exempt`` fails when a script with a main is added without a test here."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from doduo.pretrained import bundled_weights
from script_modules import OPENCV_DATA, ROOT, VTEST, run, script_module

ALOE = OPENCV_DATA / "aloeL.jpg"
BUNDLED = bundled_weights()

# scripts run by a test of this file (or another one, named)
RUN = {
    "benchmarks/ablations.py": "test_ablations_scores_the_init_row (and tests/test_ablations_runner.py)",
    "benchmarks/candidate_recall/candidate_recall.py": "test_candidate_recall_runs",
    "benchmarks/confidence/calibrate.py": "test_confidence_calibrate_and_evaluate_run",
    "benchmarks/confidence/evaluate.py": "test_confidence_calibrate_and_evaluate_run",
    "benchmarks/heldout/aloe.py": "test_aloe_runs",
    "benchmarks/heldout/aloe_before_after.py": "test_aloe_before_after_runs",
    "benchmarks/manipulation/make_table.py": "test_manipulation_make_table_merges_the_committed_reports",
    "benchmarks/network_size/before_after.py": "test_network_size_before_after_quick",
    "benchmarks/network_size/plot_curve.py": "test_plots_of_committed_results",
    "benchmarks/network_size/table.py": "test_network_size_table_of_committed_results",
    "benchmarks/performance/bench_large.py": "test_bench_large_and_refine_run",
    "benchmarks/performance/int8_check.py": "test_int8_check_runs",
    "benchmarks/performance/bench_refine.py": "test_bench_large_and_refine_run",
    "benchmarks/performance/bench_speed.py": "test_bench_speed_runs_and_reports_ratios",
    "benchmarks/refinement/select_refinement.py": "test_select_refinement_runs",
    "benchmarks/refinement/small_objects.py": "test_refinement_small_objects_runs (tests/test_refinement_scripts.py)",
    "benchmarks/rotation/select_test_rotations.py": "test_select_test_rotations_runs",
    "benchmarks/rotation/select_rotation_gate.py": "test_select_rotation_gate_runs",
    "benchmarks/rotation/gate/cost_check.py": "test_select_rotation_gate_runs",
    "benchmarks/rotation/castle_by_angle.py": "test_castle_by_angle_runs",
    "benchmarks/segment_coverage/segment_coverage.py": "test_segment_coverage_runs",
    "benchmarks/training/default_rotation/score.py": "test_wide_motion_score_runs",
    "benchmarks/training/mode_seeking/select_mode_seeking.py": "test_mode_seeking_scripts_run (tests/test_mode_seeking_script.py)",
    "benchmarks/training/cost_scale/select_cost_scale.py": "test_cost_scale_script_runs (tests/test_cost_scale_script.py)",
    "benchmarks/training/plot_curve.py": "test_plots_of_committed_results",
    "benchmarks/training/card_checks.py": "test_card_checks_measure_the_shipped_figures (tests/test_card_checks_scripts.py)",
    "benchmarks/training/default_updater_still/near_zero.py": "test_near_zero_runs (tests/test_card_checks_scripts.py)",
    "benchmarks/training/updater_gate/select_updater_gate.py": "test_select_updater_gate_runs (tests/test_card_checks_scripts.py)",
    "benchmarks/training/small_objects.py": "test_small_objects_runs",
    "benchmarks/performance/bf16_features.py": "test_bf16_features_runs (tests/test_bf16_features_script.py)",
    "benchmarks/training/default_distill_long/teacher_labels.py": "test_teacher_labels_runs",
}
# scripts not run here, and why
EXEMPT = {
    "benchmarks/performance/ab_compare.py": "checks a git revision out into a temporary worktree (changes the "
                                            "repository's worktree list) and times it against the working tree",
    "benchmarks/performance/compile_check.py": "torch.compile (inductor) needs a C++ toolchain and minutes of compilation",
    "benchmarks/performance/onnxruntime_check.py": "needs onnxruntime, which is not a dependency of doduo (measured not "
                                                   "worth one: onnxruntime_check.log)",
    "benchmarks/network_size/select_network_size.py": "the selection rule's fixed sets (up to 1080x1920) and candidates: "
                                                      "hours, no smaller run is this script's",
    "benchmarks/performance/bench_inference.py": "minutes whatever --sizes: its fixed parts (the 2048^3 fp32 and bf16 "
                                                 "matmul peaks, 32 frames at 256x256, the candidate sensitivity) have no "
                                                 "tiny size",
    "benchmarks/training/bench_amp.py": "no main: a one-off measurement that trains the default config on its videos",
    "benchmarks/training/default_distill_long/peg_flow.py": "a one-off diagnosis of one candidate: needs its weights "
                                                            "file, runs/default_distill_long/model.safetensors (not "
                                                            "committed; its commands.sh makes it)",
    "benchmarks/performance/dense_reference.py": "no main: a module of bench_speed.py (run by its test, 'authors')",
    "benchmarks/performance/alternated.py": "no main: the timing helper of int8_check.py (run by its test), "
                                            "onnxruntime_check.py and compile_check.py",
}


def _has_main(path: Path) -> bool:
    return "__main__" in path.read_text()


def test_every_script_is_run_or_exempt():
    scripts = {str(p.relative_to(ROOT)) for p in (ROOT / "benchmarks").rglob("*.py")
               if p.parent.name != "ablations" or p.name == "ablations.py"}  # benchmarks/ablations/: ablations.py's parts
    assert not set(RUN) & set(EXEMPT)
    missing = sorted(s for s in scripts if s not in RUN and s not in EXEMPT)
    assert not missing, f"add a tiny run of {missing} to this file, or an EXEMPT entry saying why not"
    assert all(_has_main(ROOT / s) for s in RUN) and set(RUN) | set(EXEMPT) <= scripts
    assert all(not _has_main(ROOT / s) for s, why in EXEMPT.items() if why.startswith("no main"))


def test_bench_speed_runs_and_reports_ratios(tmp_path):
    out = tmp_path / "speed.json"
    res = run("benchmarks/performance/bench_speed.py", "--sizes", "64x96", "--rounds", "1", "--threads", "1",
              "--contenders", "default", "dis", "--json", str(out))
    report = json.loads(out.read_text())
    kinds = {r["kind"]: r for r in report["results"]}
    assert set(kinds) == {"default", "dis"} and all(r["seconds"] > 0 and r["peak_rss_mb"] > 0 for r in kinds.values())
    ratio = kinds["default"]["seconds"] / kinds["dis"]["seconds"]
    assert f"{ratio:.1f}×" in res.stdout and "| 64x96 |" in out.with_suffix(".md").read_text()


def test_bench_speed_runs_from_a_relative_interpreter(tmp_path):
    """``PATH=.venv/bin:$PATH python ...`` gives a relative sys.executable; the children (run in the script's own
    folder) must still find it."""
    bin_dir, python = os.path.split(sys.executable)
    path = os.pathsep.join([os.path.relpath(bin_dir, ROOT), os.environ.get("PATH", "")])
    out = subprocess.run([python, "benchmarks/performance/bench_speed.py", "--sizes", "32x48", "--rounds", "1",
                          "--threads", "1", "--contenders", "dis", "--json", str(tmp_path / "s.json")],
                         capture_output=True, text=True, cwd=ROOT, timeout=300, env={**os.environ, "PATH": path})
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads((tmp_path / "s.json").read_text())["results"][0]["seconds"] > 0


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


def test_manipulation_make_table_merges_the_committed_reports(tmp_path):
    d = ROOT / "benchmarks" / "manipulation"
    run("benchmarks/manipulation/make_table.py", str(d / "manipulation.json"), str(d / "manipulation_doduo.json"),
        "--out", str(tmp_path / "t.md"))
    table = (tmp_path / "t.md").read_text()
    doduo = json.loads((d / "manipulation_doduo.json").read_text())["results"]
    assert "| oracle |" in table and "| doduo |" in table and len(doduo) == 1


def test_network_size_table_of_committed_results():
    out = run("benchmarks/network_size/table.py")
    assert out.stdout.count("\n| ") >= 4 and "before" in out.stdout and "after" in out.stdout


def test_plots_of_committed_results(tmp_path):
    run("benchmarks/network_size/plot_curve.py", str(ROOT / "benchmarks/network_size/selection.json"), str(tmp_path / "n.png"))
    run("benchmarks/training/plot_curve.py", str(ROOT / "benchmarks/training/default_mixed_c/validation.json"),
        "-o", str(tmp_path / "t.png"))
    for name in ("n.png", "t.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and (tmp_path / name).stat().st_size > 10_000


def test_bench_large_and_refine_run():
    out = run("benchmarks/performance/bench_large.py", "64", "64")
    r = json.loads(out.stdout.strip().splitlines()[-1])
    assert r["size"] == "64x64" and not r["bf16"] and r["seconds"] > 0 and r["peak_rss_mb"] > 100
    out = run("benchmarks/performance/bench_refine.py", "--sizes", "64x64", "--repeat", "1")
    assert "64x64: network " in out.stdout and "DIS refinement" in out.stdout


def test_int8_check_runs():
    out = run("benchmarks/performance/int8_check.py", "--threads", "1", "--rounds", "1", "--size", "64", "96")
    assert "float32" in out.stdout and "int8" in out.stdout and "candidate sets:" in out.stdout


def test_candidate_recall_runs(tmp_path):
    run("benchmarks/candidate_recall/candidate_recall.py", "--pairs", "1", "--ratios", "0.1", "--kinds", "shift",
        "rotation <= 90 deg", "--rotated-target", "--json", str(tmp_path / "r.json"))
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["pairs"] == 1 and r["backbone"] == "dinov2_vits14"
    recalls = [v["0.1"] for v in r["recall_within_1_cell"].values()]
    assert recalls and all(0 < x <= 1 for x in recalls) and r["recall_within_1_cell"]["shift"]["0.1"] > 0.9
    plain, widened = r["recall_within_1_cell"]["rotation <= 90 deg"]["0.1"], r["recall_within_1_cell_rotated_target"]["rotation <= 90 deg"]["0.1"]
    assert widened > plain + 0.1  # the target's four rotations offer the turned cells (this seeded pair: 0.55 -> 0.89)


def test_select_test_rotations_runs(tmp_path):
    run("benchmarks/rotation/select_test_rotations.py", "--pairs", "1", "--selection-pairs", "2", "--size", "64", "96",
        "--candidates", "1", "4", "--json", str(tmp_path / "s.json"))
    r = json.loads((tmp_path / "s.json").read_text())
    assert set(r["candidates"]) == {"1", "4"} and r["selected"] in (1, 4) and r["choice"] == "image"
    assert all(v["rotated_epe"] > 0 and v["score"] > 0 for v in r["candidates"].values())


def test_select_rotation_gate_runs(tmp_path):
    out = run("benchmarks/rotation/select_rotation_gate.py", "--pairs", "1", "--selection-pairs", "2", "--size", "64", "96",
              "--json", str(tmp_path / "g.json"))
    r = json.loads((tmp_path / "g.json").read_text())
    assert len(r["candidates"]) == 21 and r["candidates"]["plain"]["score"] > 0  # the plain model and the rule's 20
    assert r["selected"] is None or r["selected"] in r["candidates"]
    assert len(r["per_pair"]) == 4 and all(len(p["mean_confidence"]) == 8 for p in r["per_pair"])
    assert "selected:" in out.stdout
    cost = run("benchmarks/rotation/gate/cost_check.py", "--sizes", "64x96", "--rounds", "1")
    line = next(t for t in cost.stdout.splitlines() if t.startswith("64x96: gate confidence"))
    assert "same flow: True" in line or "sure: no turn" not in line  # a pair the gate is sure of: the plain flow
    out = run("benchmarks/rotation/select_rotation_gate.py", "--pairs", "1", "--selection-pairs", "2", "--size", "64", "96",
              "--margins", "0", "0.05", "--moderate", "1", "--incumbent", "N=8 gate=0.1 margin=0.05", "--json", str(tmp_path / "m.json"))
    r = json.loads((tmp_path / "m.json").read_text())
    assert len(r["candidates"]) == 21 and r["margins"] == [0.0, 0.05]
    assert all(v["moderate_epe"] > 0 for v in r["candidates"].values())
    assert r["selected"] is not None and r["selected"] in r["candidates"]  # with an incumbent: it or a better one


def test_gate_rule_with_the_moderate_set_keeps_the_incumbent_unless_clearly_better():
    sys.path.insert(0, str(ROOT / "benchmarks" / "rotation"))
    gate = script_module("benchmarks/rotation/select_rotation_gate.py", "gate")
    keys = [gate.key(c) for c in gate.candidates((0.0, 0.1))]

    def results(better: str, mean: float) -> dict:
        r = {k: {"score": 10.0, "rotated_epe": 80.0, "moderate_epe": 20.0} for k in keys}  # mean 50 everywhere
        r[better] = {"score": 10.0, "rotated_epe": mean, "moderate_epe": mean}
        return r

    inc = "N=8 gate=0.1 margin=0.1"
    assert gate.choose(results("N=4 gate=0.2 margin=0.0", 48.0), (0.0, 0.1), inc) == inc  # 4 % better: not enough
    assert gate.choose(results("N=4 gate=0.2 margin=0.0", 45.0), (0.0, 0.1), inc) == "N=4 gate=0.2 margin=0.0"
    worse = results("N=4 gate=0.2 margin=0.0", 10.0)
    worse["N=4 gate=0.2 margin=0.0"]["score"] = 10.2  # +2 %: fails the selection bound
    assert gate.choose(worse, (0.0, 0.1), inc) == inc
    assert gate.choose(results("N=4 gate=0.2 margin=0.0", 48.0), (0.0, 0.1)) is None  # no incumbent: 4 % below plain
    assert gate.choose(results("N=4 gate=0.2 margin=0.0", 45.0), (0.0, 0.1)) == "N=4 gate=0.2 margin=0.0"


def test_wide_motion_score_runs(tmp_path):
    out = run("benchmarks/training/default_rotation/score.py", str(BUNDLED), "--pairs", "1", "--selection-pairs", "2",
              "--size", "64", "96", "--small-object-pairs", "1", "--json", str(tmp_path / "w.json"))
    r = json.loads((tmp_path / "w.json").read_text())
    shipped, again = r["candidates"]["shipped"], r["candidates"][str(BUNDLED)]
    assert shipped["as_shipped"] == again["as_shipped"]  # the bundled file loaded as shipped is the default
    assert shipped["as_shipped"]["small_object_epe"] > 0 and "small-object EPE" in out.stdout
    assert r["selected"] == "shipped" and "selected: shipped" in out.stdout  # no gain: nothing replaces it


def _score_script():
    """benchmarks/training/default_rotation/score.py as a module (its rules)."""
    return script_module("benchmarks/training/default_rotation/score.py", "score")


def _candidate(shipped_score: float, rotated: float, alone: float) -> dict:
    """One candidate's scores as score.py records them."""
    return {"as_shipped": {"score": shipped_score, "rotated_epe": rotated}, "network_alone": {"score": alone}}


def test_wide_motion_rule_can_bound_the_network_alone():
    """``score.py --network-slack``: a candidate whose network alone got worse by more than the slack is out."""
    score, r = _score_script(), _candidate
    results = {"shipped": r(10.0, 80.0, 18.0), "a": r(9.9, 70.0, 19.0), "b": r(9.95, 75.0, 18.1), "c": r(10.5, 60.0, 17.0)}
    assert score.choose(results) == "a"  # the first round's rule: the lowest rotated EPE within the score bound
    assert score.choose(results, 0.01) == "b"  # a's network alone is 5.6 % worse
    assert score.choose(results, 0.001) == "shipped"


def test_network_rule_wants_the_network_alone_better_and_the_default_kept():
    """``score.py --rule network``: the network alone > 1 % better, the shipped default's two scores within 1 %."""
    score, r = _score_script(), _candidate
    results = {"shipped": r(10.0, 80.0, 18.0), "a": r(10.05, 80.5, 17.5), "b": r(10.0, 79.0, 17.9),
               "c": r(10.2, 70.0, 16.0), "d": r(9.0, 81.0, 16.0)}
    assert score.choose_network(results) == "a"  # b gains only 0.6 %; c's score and d's rotated EPE grow > 1 %
    del results["a"]
    assert score.choose_network(results) == "shipped"
    # since "A small-object set": the default's small-object EPE may grow by at most 1 % (unscored results pass)
    results = {"shipped": r(10.0, 80.0, 18.0), "a": r(10.05, 80.5, 17.5), "b": r(10.0, 79.0, 17.7)}
    results["shipped"]["as_shipped"]["small_object_epe"] = 50.0
    results["a"]["as_shipped"]["small_object_epe"] = 56.0
    results["b"]["as_shipped"]["small_object_epe"] = 50.4
    assert score.choose_network(results) == "b" and score.choose(results) == "shipped"  # b's rotated gain is < 5 %
    results["b"]["as_shipped"]["rotated_epe"] = 70.0
    assert score.choose(results) == "b"


def test_select_refinement_runs(tmp_path):
    out = run("benchmarks/refinement/select_refinement.py", "--json", str(tmp_path / "r.json"), "--pairs", "2", "--size", "64", "96")
    r = json.loads((tmp_path / "r.json").read_text())
    assert r["selected"] in r["candidates"] and f"selected: {r['selected']}" in out.stdout
    assert all(c["score"] > 0 for c in r["candidates"].values())


@pytest.mark.skipif(not ALOE.is_file(), reason="needs opencv-doc's aloeL.jpg / aloeR.jpg / aloeGT.png")
def test_aloe_runs(tmp_path):
    run("benchmarks/heldout/aloe.py", "--size", "64", "64", "--methods", "dis", "--json", str(tmp_path / "a.json"))
    r = json.loads((tmp_path / "a.json").read_text())
    assert r["size"] == [64, 64] and r["results"]["dis"]["working_size"] == [64, 64]
    assert r["results"]["dis"]["n_points"] > 1_000_000 and 0 < r["results"]["dis"]["delta_avg"] < 1


@pytest.mark.slow  # two loads of the default model
@pytest.mark.skipif(not ALOE.is_file(), reason="needs opencv-doc's aloeL.jpg / aloeR.jpg / aloeGT.png")
def test_aloe_before_after_runs():
    out = run("benchmarks/heldout/aloe_before_after.py", "--size", "64", "64")
    assert out.stdout.count("EPE") == 2 and "after (shipped)" in out.stdout


@pytest.mark.slow  # the default model through the flow, articulation and manipulation benchmarks (tiny settings)
def test_network_size_before_after_quick(tmp_path):
    pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
    from doduo.eval.castle import DEFAULT_ROOT

    if not Path(DEFAULT_ROOT).is_dir():
        pytest.skip("Debian visp-images-data not installed (the flow benchmarks' Castle-simu)")
    run("benchmarks/network_size/before_after.py", "--quick", "--variants", "after", "--out", str(tmp_path))
    flow = json.loads((tmp_path / "flow_after.json").read_text())
    assert flow["quick"] and set(flow["result"]["models"]["doduo"]) >= {"castle", "motorcycle", "stress"}
    art = json.loads((tmp_path / "articulation_after.json").read_text())["result"]["summaries"]["doduo"]
    assert art["revolute"]["n"] + art.get("prismatic", {}).get("n", 0) == 2
    man = json.loads((tmp_path / "manipulation_after.json").read_text())["result"]
    assert man["results"]["doduo"]["peg"]["episodes"] == 1 and man["record"]["methods"] == ["doduo"]


@pytest.mark.slow  # the quick flow benchmarks of the bundled weights, through `doduo eval flow`
def test_ablations_scores_the_init_row(tmp_path):
    from doduo.eval.castle import DEFAULT_ROOT

    if not Path(DEFAULT_ROOT).is_dir():
        pytest.skip("Debian visp-images-data not installed (the flow benchmarks' Castle-simu)")
    run("benchmarks/ablations.py", "--rows", "init", "--init", str(BUNDLED), "--quick", "--runs", str(tmp_path / "runs"),
        "--out", str(tmp_path / "out"))
    row = json.loads((tmp_path / "out" / "results.json").read_text())["rows"]["init"]
    assert row["trained_steps"] == 0 and row["benchmark_settings"]["quick"] is True
    from doduo.eval.fingerprint import file_sha256

    assert row["record"]["weights"][str(BUNDLED)]["sha256"] == file_sha256(BUNDLED)
    assert all(v is not None for v in row["metrics"].values())
    assert "| init: init weights, no training (reference) |" in (tmp_path / "out" / "table.md").read_text()


def test_castle_by_angle_runs(tmp_path):
    """Castle-simu's frames grouped by the camera's rotation from frame 1 (the committed record's bins), DIS scored."""
    from doduo.eval.castle import DEFAULT_ROOT

    if not Path(DEFAULT_ROOT).is_dir():
        pytest.skip("Debian visp-images-data not installed (the flow benchmarks' Castle-simu)")
    out = run("benchmarks/rotation/castle_by_angle.py", "--methods", "dis", "--json", str(tmp_path / "c.json"))
    r = json.loads((tmp_path / "c.json").read_text())
    assert [b["frames"] for b in r["bins"]] == [[2, 13], [14, 20], [21, 40]]  # rotation 0.1-10.6, 12.3-24.4, 26.6-50.9 deg
    assert r["bins"][2]["rotation"][1] > 50 and r["bins"][2]["zoom"][1] > 1.6
    dis = r["methods"]["dis"]
    assert abs(dis["delta_avg"] - 0.552) < 0.01  # the Castle benchmark's DIS figure (docs/evaluation.md)
    assert dis["delta_avg_by_bin"][0] > 0.9 > 0.2 > dis["delta_avg_by_bin"][2]  # DIS holds at small rotation, fails beyond 25 deg
    assert "dis: delta_avg" in out.stdout


def test_castle_by_angle_needs_a_turning_camera():
    cba = script_module("benchmarks/rotation/castle_by_angle.py", "cba")
    import numpy as np

    assert cba.gap_buckets(np.array([0.0, 5.0, 11.0, 13.0, 30.0, 40.0])) == [(1, 2), (3, 3), (4, 5)]
    with pytest.raises(ValueError, match="does not grow"):
        cba.gap_buckets(np.array([0.0, 30.0, 10.0, 40.0]))


def test_small_objects_runs(tmp_path):
    run("benchmarks/training/small_objects.py", "--pairs", "2", "--json", str(tmp_path / "s.json"))
    (r,) = json.loads((tmp_path / "s.json").read_text())["models"].values()
    assert r["as_shipped"]["pixels"] == r["network_alone"]["pixels"] >= 400
    assert all(0 < v["object_epe"] < 200 and 0 <= v["object_within_8"] <= 1 for v in r.values())


def test_teacher_labels_runs(tmp_path):
    run("benchmarks/training/default_distill_long/teacher_labels.py", "--pairs", "2", "--by-confidence", "0.9",
        "--json", str(tmp_path / "t.json"))
    r = json.loads((tmp_path / "t.json").read_text())
    assert 0.0 <= r["by_confidence"]["0.9"]["object_labelled"] <= 1.0
    assert r["pixels"]["object"] >= 400 and r["pixels"]["background"] > 10 * r["pixels"]["object"]
    assert all(0.0 <= r[k] <= 1.0 for k in ("object_labelled", "background_labelled", "object_labels_within_2px"))

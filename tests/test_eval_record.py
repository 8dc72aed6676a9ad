"""The common benchmark record (doduo.eval.record) and runner (doduo.eval.harness): values, merging, and the
report writers that carry it (flow, TAP-Vid, articulation, manipulation)."""
from __future__ import annotations

import hashlib
import json

import numpy as np
import pytest
import torch

import doduo
from doduo.cli import main
from doduo.eval.fingerprint import arrays_sha256, data_sha256, file_sha256, model_sha256
from doduo.eval.harness import run_methods
from doduo.eval.record import RECORD_KEY, command_line, data_entry, make_record, merge_records, weights_entry
from doduo.pretrained import weights_file

FIELDS = {"benchmark", "methods", "data", "weights", "machine", "command", "date"}


def test_record_fields_hold_the_weights_digest_machine_and_command():
    rec = make_record("flow", ["doduo", "dis"], {"pair": data_entry("in-memory", "ab" * 32)}, device="cpu",
                      argv=["/somewhere/.venv/bin/doduo", "eval", "flow", "--json", "my report.json"])
    assert set(rec) == FIELDS and rec["benchmark"] == "flow" and rec["methods"] == ["doduo", "dis"]
    bundled = weights_file("doduo")
    assert rec["weights"]["doduo"] == {"file": bundled.name, "sha256": file_sha256(bundled)}
    assert rec["weights"]["dis"] == {"file": None, "sha256": None}  # a baseline: no weights file
    assert rec["data"] == {"pair": {"source": "in-memory", "sha256": "ab" * 32}}
    m = rec["machine"]
    assert m["torch_threads"] == torch.get_num_threads() and m["torch"] == torch.__version__ and m["device"] == "cpu"
    assert m["cpu_count"] >= 1 and m["cpu"] and len(m["load_average"]) == 3
    assert rec["command"] == "doduo eval flow --json 'my report.json'"
    assert rec["date"].endswith("+00:00") and rec["date"][:2] == "20"
    json.dumps(rec)  # serialisable as it is


def test_command_line_names_the_program_as_called(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "b").mkdir()
    assert command_line(["/x/src/doduo/__main__.py", "eval", "tapvid"]) == "python -m doduo eval tapvid"
    assert command_line([str(tmp_path / "b" / "s.py"), "--n", "2"]) == "b/s.py --n 2"
    assert command_line(["/elsewhere/s.py"]) == "/elsewhere/s.py"
    assert command_line([]) == ""


def test_merged_record_keeps_every_method_and_the_earlier_runs():
    first = make_record("flow", ["zero", "dis"], {"a": data_entry("x", "1")}, argv=["doduo", "eval", "flow"])
    second = make_record("flow", ["dis", "doduo"], {"a": data_entry("x", "1")}, argv=["doduo", "eval", "flow", "--merge"])
    merged = merge_records(first, second)
    assert merged["methods"] == ["zero", "dis", "doduo"] and merged["command"] == "doduo eval flow --merge"
    assert set(merged["weights"]) == {"zero", "dis", "doduo"}
    assert [r["command"] for r in merged["merged_from"]] == ["doduo eval flow"]
    third = merge_records(merged, second)
    assert len(third["merged_from"]) == 2 and "merged_from" not in third["merged_from"][1]
    assert merge_records(None, second) == second  # an old report without a record


def test_arrays_digest_sees_every_byte_and_data_digest_is_unchanged():
    a, b = np.arange(12, dtype=np.uint8).reshape(3, 4), np.ones(5)
    assert arrays_sha256([a, b]) == arrays_sha256([a.copy(), b.copy()])
    changed = a.copy()
    changed[2, 3] += 1
    assert len({arrays_sha256([a, b]), arrays_sha256([changed, b]), arrays_sha256([a.astype(np.int16), b]),
                arrays_sha256([b, a])}) == 4
    video, pts, occ = np.zeros((2, 4, 4, 3), np.uint8), np.full((1, 2, 2), 0.5, np.float32), np.zeros((1, 2), bool)
    h = hashlib.sha256(b"v|")  # data_sha256 as written before the arrays digest shared its helper
    for key, x in (("video", video), ("points", pts), ("occluded", occ)):
        h.update(f"{key}|{x.dtype}|{x.shape}|".encode() + x.tobytes())
    assert data_sha256({"v": {"video": video, "points": pts, "occluded": occ}}) == h.hexdigest()


class _Model:
    def __init__(self, name):
        self.name = name


def test_run_methods_loads_labels_times_and_skips():
    loaded, done = [], []

    def load(name, device="cpu", **opts):
        if name == "missing":
            raise FileNotFoundError("no such weights")
        loaded.append((name, device, opts))
        return _Model(name)

    runs = run_methods(["a", "missing", "b"], lambda name, model: {"got": model.name}, device="cpu",
                       options={"b": {"bf16": True}}, load=load, label=lambda n, o: n + (" (bf16)" if o else ""),
                       skip=(FileNotFoundError,), progress=lambda r: done.append(r.label))
    assert [r.label for r in runs] == ["a", "missing", "b (bf16)"] and done == ["a", "missing", "b (bf16)"]
    assert loaded == [("a", "cpu", {}), ("b", "cpu", {"bf16": True})]
    assert runs[0].result == {"got": "a"} and runs[2].result == {"got": "b"} and runs[2].options == {"bf16": True}
    assert runs[1].skipped == "FileNotFoundError: no such weights" and runs[1].result is None
    assert runs[0].weights["model_sha256"] == model_sha256(_Model("a")) and runs[0].weights["sha256"] is None
    with pytest.raises(FileNotFoundError):
        run_methods(["missing"], lambda n, m: None, load=load)
    with pytest.raises(ValueError, match="given twice"):
        run_methods(["a", "a"], lambda n, m: None, load=load)


def test_flow_report_records_its_data_and_models(tmp_path):
    from doduo.eval.benchmarks import QUICK
    from doduo.eval.stress import make_stress_set

    out = tmp_path / "r.json"
    base = ["eval", "flow", "--quick", "--only", "stress", "--json", str(out), "--quiet", "--threads", "1"]
    assert main(base + ["--methods", "zero"]) == 0
    rec = json.loads(out.read_text())[RECORD_KEY]
    pairs = make_stress_set(QUICK["stress_size"], tuple(QUICK["stress_images"]), QUICK["stress_per_image"])
    assert rec["benchmark"] == "flow" and rec["methods"] == ["zero"]
    assert rec["data"]["stress"]["sha256"] == arrays_sha256([a for p in pairs for a in (p.source, p.target, p.points, p.truth)])
    assert rec["weights"]["zero"]["model_sha256"] == model_sha256(doduo.load("zero"))
    assert rec["machine"]["torch_threads"] == 1
    # --merge: the same spelling as articulation and manipulation
    assert main(base + ["--methods", "dis", "--merge", str(out)]) == 0
    res = json.loads(out.read_text())
    assert list(res["models"]) == ["zero", "dis"] and res[RECORD_KEY]["methods"] == ["zero", "dis"]
    assert len(res[RECORD_KEY]["merged_from"]) == 1
    assert main(base + ["--methods", "dis", "--merge", str(tmp_path / "none.json")]) == 1


def test_tapvid_results_record_the_data_and_model_digests():
    from doduo.baselines.simple import ZeroFlow
    from doduo.eval.runner import evaluate_tapvid

    rng = np.random.default_rng(0)
    data = {"v": {"video": rng.integers(0, 255, (3, 32, 32, 3), dtype=np.uint8),
                  "points": rng.uniform(0.2, 0.8, (4, 3, 2)), "occluded": np.zeros((4, 3), bool)}}
    res = evaluate_tapvid(ZeroFlow(), data, resolution=(32, 32), progress=False, model_name="zero")
    rec = res[RECORD_KEY]
    assert rec["benchmark"] == "tapvid" and rec["methods"] == ["zero"]
    assert rec["data"] == {"in-memory": {"source": "<in-memory>", "sha256": data_sha256(data)}}
    assert rec["weights"]["zero"]["model_sha256"] == res["config"]["weights_sha256"] == model_sha256(ZeroFlow())


def test_manipulation_report_records_and_merges(tmp_path):
    pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
    out, md = tmp_path / "m.json", tmp_path / "m.md"
    base = ["eval", "manipulation", "--task", "peg", "--episodes", "1", "--max-iters", "1", "--size", "64", "--quiet",
            "--json", str(out)]
    assert main(base + ["--methods", "oracle"]) == 0
    first = json.loads(out.read_text())
    assert first[RECORD_KEY]["benchmark"] == "manipulation" and first[RECORD_KEY]["methods"] == ["oracle"]
    assert first[RECORD_KEY]["weights"]["oracle"] == {"file": None, "sha256": None}  # no model: no fingerprint
    assert first["settings"]["weights_sha256"] == {"oracle": None}  # the old key is kept
    assert main(base + ["--methods", "zero", "--merge", str(out), "--markdown", str(md)]) == 0
    merged = json.loads(out.read_text())
    assert list(merged["results"]) == ["oracle", "zero"] and merged["settings"]["models"] == ["oracle", "zero"]
    assert merged["results"]["oracle"] == first["results"]["oracle"]
    assert "| oracle | 1/1 |" in md.read_text() and "| zero | 0/1 |" in md.read_text()
    from doduo.manipulation.bench import merge_reports

    other = json.loads(json.dumps(first))
    other["settings"]["episodes"] = 2
    with pytest.raises(ValueError, match="other episodes"):
        merge_reports(first, other)


def test_articulation_report_records_the_scenes_and_weights():
    pytest.importorskip("doduo.sim", reason="mujoco is not installed (pip install mujoco; scripts/setup.sh does)")
    from doduo.articulation.report import make_report, merge_reports

    settings = {"n": 30, "seed": 0, "size": 256, "joint": "known", "auto_mask": False, "stride": 2, "threshold": 0.03}
    r = make_report({"oracle": {}, "doduo": {}, "gone": {"skipped": "x"}}, {}, settings, argv=["doduo", "eval", "articulation"])
    rec = r[RECORD_KEY]
    assert rec["methods"] == ["oracle", "doduo"] and rec["command"] == "doduo eval articulation"
    assert rec["weights"]["doduo"]["sha256"] == r["weights"]["doduo"]["sha256"] == weights_entry("doduo")["sha256"]
    (scenes,) = rec["data"].values()
    assert scenes["sha256"] is None and "n 30, seed 0, 256 px" in scenes["source"]
    merged = merge_reports(r, make_report({"dis": {}}, {}, settings))
    assert merged[RECORD_KEY]["methods"] == ["oracle", "doduo", "dis"] and len(merged[RECORD_KEY]["merged_from"]) == 1

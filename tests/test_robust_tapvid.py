"""Untrusted TAP-Vid files (issue 16): a crafted pickle cannot run code, damaged files are one error,
and a resumed evaluation never mixes results of a changed data file (or weights) at the same path."""
from __future__ import annotations

import os
import pickle

import numpy as np
import pytest

from doduo.baselines.simple import ZeroFlow
from doduo.cli import main
from doduo.eval import runner
from doduo.eval.tapvid import load_tapvid_pickle, write_tapvid_pickle


class _SideEffect:
    """Pickles to a call of ``os.system`` (what a crafted file does)."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def _entry(seed: int = 0, t: int = 3, n: int = 5) -> dict:
    rng = np.random.default_rng(seed)
    return {"video": (rng.random((t, 32, 32, 3)) * 255).astype(np.uint8),
            "points": rng.uniform(0.2, 0.8, (n, t, 2)).astype(np.float32), "occluded": np.zeros((n, t), bool)}


def test_crafted_pickle_runs_no_code(tmp_path, capsys):
    marker = tmp_path / "pwned"
    payload = {"v": {**_entry(), "video": _SideEffect(marker)}}
    for proto in (2, 4, 5):
        (tmp_path / "evil.pkl").write_bytes(pickle.dumps(payload, protocol=proto))
        with pytest.raises(ValueError, match=r"refusing (posix|os|nt)\.system"):
            load_tapvid_pickle(tmp_path / "evil.pkl")
    rc = main(["eval", "tapvid", "--data", str(tmp_path / "evil.pkl"), "--model", "zero", "--json",
               str(tmp_path / "r.json"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 1 and err.startswith("doduo eval tapvid: error:") and "\n" not in err
    assert not marker.exists()  # the side effect never happened
    assert not (tmp_path / "r.json").exists()


@pytest.mark.parametrize("proto", [2, 3, 4, 5])
def test_official_layouts_still_load(tmp_path, proto):
    davis = {"a": _entry(0), "b": _entry(1)}
    (tmp_path / "d.pkl").write_bytes(pickle.dumps(davis, protocol=proto))
    got = load_tapvid_pickle(tmp_path / "d.pkl")
    assert list(got) == ["a", "b"] and np.array_equal(got["b"]["video"], davis["b"]["video"])
    import io

    from PIL import Image

    def jpeg(frame):
        buf = io.BytesIO()
        Image.fromarray(frame).save(buf, format="JPEG")
        return buf.getvalue()

    kinetics = [{**_entry(2), "video": [jpeg(f) for f in _entry(2)["video"]]}]  # a list, frames JPEG bytes
    (tmp_path / "k.pkl").write_bytes(pickle.dumps(kinetics, protocol=proto))
    got = load_tapvid_pickle(tmp_path / "k.pkl")
    assert list(got) == ["0"] and got["0"]["video"].shape == (3, 32, 32, 3)


@pytest.mark.parametrize("content", [b"", b"\x80\x04\x95garbage", b"not a pickle at all"])
def test_damaged_pickles_are_one_error(tmp_path, content):
    (tmp_path / "bad.pkl").write_bytes(content)
    with pytest.raises(ValueError, match="not a readable TAP-Vid pickle"):
        load_tapvid_pickle(tmp_path / "bad.pkl")


def test_resume_record_fingerprints_data_and_weights(tmp_path):
    path, side = tmp_path / "d.pkl", tmp_path / "r.partial.json"
    write_tapvid_pickle(path, {"v": _entry(0)})
    first = runner.evaluate_shard(ZeroFlow(), path, resume_path=side, progress=False, model_name="zero")
    stored = side.read_text()
    assert len(first.config["data_sha256"]) == 64 and len(first.config["weights_sha256"]) == 64
    write_tapvid_pickle(path, {"v": _entry(7)})  # other data, same path, same video name
    again = runner.evaluate_shard(ZeroFlow(), path, resume_path=side, progress=False, model_name="zero")
    fresh = runner.evaluate_shard(ZeroFlow(), path, progress=False, model_name="zero")
    strip = lambda r: {k: v for k, v in r.per_video["v"].items() if k != "seconds"}  # noqa: E731
    assert strip(again) == strip(fresh) != strip(first)  # not the stored result of the old file
    assert side.read_text() != stored


def test_weights_fingerprint_follows_the_weights():
    import torch

    from doduo.eval.fingerprint import model_sha256
    from doduo.model import DoduoModel
    from doduo.models.doduo_net import DoduoNet

    torch.manual_seed(0)
    a = DoduoModel(DoduoNet(None))
    b = DoduoModel(DoduoNet(None))
    assert model_sha256(a) != model_sha256(b)  # other weights, same class and name
    b.net.load_state_dict(a.net.state_dict())
    assert model_sha256(a) == model_sha256(b)

"""benchmarks/refinement/small_objects.py: it runs, and its guard gives back the flow a refinement spoils."""
from __future__ import annotations

import json

import cv2
import numpy as np

from script_modules import run, script_module


def test_refinement_small_objects_runs(tmp_path):
    out = run("benchmarks/refinement/small_objects.py", "--pairs", "2", "--selection-pairs", "2", "--only", "shipped",
              "--only", "peak > 0.5, moved > 8 px, zero", "--only", "coarsest scale 1", "--json", str(tmp_path / "r.json"))
    res = json.loads((tmp_path / "r.json").read_text())
    assert len(res) == 3 and "coarsest scale 1" in out.stdout
    assert all(np.isfinite(r["small_objects"]["object_epe"]) and r["selection"]["score"] > 0 for r in res.values())


def shifted_noise() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A 64 x 64 blurred-noise pair whose content moves by -8 px in x, and that exact flow [64, 64, 2]."""
    rng = np.random.default_rng(0)
    img = cv2.GaussianBlur(rng.integers(0, 255, (64, 96)).astype(np.uint8), (3, 3), 0)
    exact = np.zeros((64, 64, 2), np.float32)
    exact[..., 0] = -8.0
    return img[:, 8:72].copy(), img[:, 16:80].copy(), exact


def test_refinement_guard_keeps_the_flow_the_refinement_spoils():
    """The guard's patch error is ~0 for the exact flow of a shifted pair and large for no flow, so where a
    refinement replaced the exact flow by zero, the guard gives the exact flow back."""
    mod = script_module("benchmarks/refinement/small_objects.py", "refinement_small_objects")
    src, dst, exact = shifted_noise()
    inner = (slice(8, -8), slice(16, -8))
    assert mod.patch_error(src, dst, exact, 9, False)[inner].max() < 1.0
    assert mod.patch_error(src, dst, np.zeros_like(exact), 9, False)[inner].mean() > 10.0
    guard = mod.Guarded(base=lambda s, d, f: np.zeros_like(f))  # a "refinement" that spoils everything
    np.testing.assert_array_equal(guard(src, dst, exact)[inner], exact[inner])


def test_two_scales_takes_the_finer_pass_only_where_its_patches_are_better(monkeypatch):
    """Where the shipped pass spoils the exact flow and the finer pass keeps it, the finer pass's flow is taken;
    where the finer pass is the wrong one, the shipped pass's is kept."""
    mod = script_module("benchmarks/refinement/small_objects.py", "refinement_small_objects")
    src, dst, exact = shifted_noise()
    shipped, finer = exact.copy(), exact.copy()
    shipped[:32] = 0.0  # the shipped pass pulls the top half to zero motion
    finer[32:, :, 0] = -2.0  # the finer pass gets the bottom half wrong
    monkeypatch.setattr(mod, "CoarsestScale", lambda level, base: (lambda s, d, f: finer))
    out = mod.TwoScales(base=lambda s, d, f: shipped)(src, dst, exact)
    np.testing.assert_array_equal(out[8:24, 16:-8], exact[8:24, 16:-8])  # the finer pass's, right there
    np.testing.assert_array_equal(out[40:56, 16:-8], exact[40:56, 16:-8])  # the shipped pass's, right there

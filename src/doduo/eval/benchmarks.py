"""``doduo eval flow``: every offline flow benchmark with real ground truth, for several models.

* ``castle`` — ViSP Castle-simu as a TAP-Vid video (:mod:`doduo.eval.castle`), the TAP-Vid protocol
  (first mode, 256x256, forward-backward occlusion), including a long-range breakdown.
* ``motorcycle`` — Middlebury Motorcycle stereo at 320x480 (:mod:`doduo.eval.stereo`).
* ``stress`` — scikit-image photographs under homographies / non-rigid warps with lighting changes
  (:mod:`doduo.eval.stress`).
* ``rotation`` — the same photographs turned by 25–60° and zoomed by ×0.7–1.4, relit
  (:func:`doduo.eval.stress.make_rotation_set`; issue 23).

``quick=True`` shrinks each one (for tests and smoke checks); its numbers are not comparable with
the full ones.
"""
from __future__ import annotations

import platform
import time
from typing import Mapping, Optional, Sequence

import numpy as np
from tqdm.auto import tqdm

from ..interface import CorrespondenceModel
from .castle import castle_tapvid
from .fingerprint import arrays_sha256, data_sha256
from .harness import run_methods
from .pairs import epe_scores, mean_of
from .record import RECORD_KEY, data_entry, make_record, merge_records
from .tapvid_protocol import ProtocolConfig
from .runner import evaluate_tapvid
from .stereo import evaluate_motorcycle
from .stress import IMAGES, make_rotation_set, make_stress_set

BENCHMARKS = ("castle", "motorcycle", "stress", "rotation")
FULL = {"castle_frames": list(range(1, 41)), "castle_points": 256, "motorcycle_size": [320, 480],
        "stress_size": 256, "stress_images": list(IMAGES[:4]), "stress_per_image": 2,
        "rotation_size": 256, "rotation_images": list(IMAGES), "rotation_per_image": 2}
QUICK = {"castle_frames": list(range(1, 41, 4)), "castle_points": 48, "motorcycle_size": [160, 240],
         "stress_size": 128, "stress_images": list(IMAGES[:2]), "stress_per_image": 1,
         "rotation_size": 128, "rotation_images": list(IMAGES[:2]), "rotation_per_image": 1}


def prepare_data(settings: dict, only: Sequence[str]) -> dict:
    """Build every benchmark's inputs once (shared by all models)."""
    data = {}
    if "castle" in only:
        data["castle"] = {"castle-simu": castle_tapvid(num_points=settings["castle_points"], frames=settings["castle_frames"])}
    if "motorcycle" in only:
        from .stereo import load_motorcycle

        data["motorcycle"] = load_motorcycle()
    if "stress" in only:
        data["stress"] = make_stress_set(settings["stress_size"], tuple(settings["stress_images"]), settings["stress_per_image"])
    if "rotation" in only:
        data["rotation"] = make_rotation_set(settings["rotation_size"], tuple(settings["rotation_images"]),
                                             settings["rotation_per_image"])
    return data


def evaluate_stress(model: CorrespondenceModel, pairs) -> dict:
    """Mean scores per warp kind: ``{'homography': ..., 'nonrigid': ...}``."""
    out = {}
    for kind in sorted({p.kind for p in pairs}):
        start = time.perf_counter()
        scores = [epe_scores(model.match(p.source, p.target, p.points.astype(np.float32)).points.numpy(), p.truth)
                  for p in pairs if p.kind == kind]
        out[kind] = {**mean_of(scores), "seconds": round(time.perf_counter() - start, 3)}
    return out


def evaluate_model(model: CorrespondenceModel, data: dict, settings: dict, progress: bool = False) -> dict:
    """All prepared benchmarks for one model."""
    out = {}
    if "castle" in data:
        res = evaluate_tapvid(model, data["castle"], ProtocolConfig(query_mode="first"), (256, 256), progress=progress)
        out["castle"] = res["mean"]
    if "motorcycle" in data:
        out["motorcycle"] = evaluate_motorcycle(model, tuple(settings["motorcycle_size"]), data["motorcycle"])
    if "stress" in data:
        out["stress"] = evaluate_stress(model, data["stress"])
    if "rotation" in data:
        out["rotation"] = evaluate_stress(model, data["rotation"])["rotation"]
    return out


def run_benchmarks(models: Sequence[str], quick: bool = False, only: Optional[Sequence[str]] = None, device: str = "cpu",
                   progress: bool = True, options: Optional[Mapping[str, dict]] = None,
                   argv: Optional[Sequence[str]] = None) -> dict:
    """Run the benchmarks for each model name / checkpoint path (``options``: further :func:`doduo.load`
    options per name; such a model is reported as e.g. ``"<name> (bf16)"``, see :func:`model_label`).

    Returns:
        ``{"settings": ..., "models": {name: {"castle": ..., "motorcycle": ..., "stress": ...,
        "seconds": total}}, "record": ...}`` (``record``: :func:`doduo.eval.record.make_record`, ``argv``
        the command's words for it).
    """
    only = list(only or BENCHMARKS)
    unknown = set(only) - set(BENCHMARKS)
    if unknown:
        raise ValueError(f"unknown benchmark(s) {sorted(unknown)}; choose from {', '.join(BENCHMARKS)}")
    settings = dict(QUICK if quick else FULL, quick=quick, benchmarks=only)
    data = prepare_data(settings, only)
    bar = tqdm(total=len(models), desc="models", unit="model", disable=not progress)
    runs = run_methods(list(models), lambda name, model: evaluate_model(model, data, settings, progress=progress),
                       device=device, options=options, label=model_label, progress=lambda run: bar.update())
    bar.close()
    results = {r.label: {**r.result, "seconds": r.seconds} for r in runs}
    import torch

    settings["machine"] = f"{platform.machine()}, {torch.get_num_threads()} torch threads, torch {torch.__version__}"
    record = make_record("flow", list(results), data_record(data), {r.label: r.weights for r in runs}, device, argv)
    return {"settings": settings, "models": results, RECORD_KEY: record}


def data_record(data: dict) -> dict:
    """The record's ``data`` block of :func:`prepare_data`'s inputs: each one's source and sha256."""
    out = {}
    if "castle" in data:
        out["castle"] = data_entry("doduo.eval.castle.castle_tapvid (ViSP Castle-simu)", data_sha256(data["castle"]))
    if "motorcycle" in data:
        out["motorcycle"] = data_entry("skimage.data.stereo_motorcycle (Middlebury 2014)", arrays_sha256(data["motorcycle"]))
    if "stress" in data:
        arrays = [a for p in data["stress"] for a in (p.source, p.target, p.points, p.truth)]
        out["stress"] = data_entry("doduo.eval.stress.make_stress_set (scikit-image photos)", arrays_sha256(arrays))
    if "rotation" in data:
        arrays = [a for p in data["rotation"] for a in (p.source, p.target, p.points, p.truth)]
        out["rotation"] = data_entry("doduo.eval.stress.make_rotation_set (scikit-image photos)", arrays_sha256(arrays))
    return out


def model_label(name: str, options: Mapping[str, object]) -> str:
    """The results key of model ``name`` loaded with ``options``: ``"doduo"``, ``"doduo (bf16)"``,
    ``"doduo (bf16, 256x320, max_pixels 0)"``, ``"doduo (refine none)"``, ``"doduo (bf16 features)"``,
    ``"doduo (fp32)"`` (``bf16=False`` given), ``"doduo (mode seeking off)"``."""
    parts = []
    if "bf16" in options:
        mode = options["bf16"]
        parts.append("fp32" if mode is False else "bf16" if mode in (True, "prior") else f"bf16 {mode}")
    if "refine" in options:
        parts.append(f"refine {options['refine'] or 'none'}")
    if options.get("resolution"):
        parts.append("x".join(str(int(v)) for v in options["resolution"]))
    if "max_pixels" in options:
        parts.append(f"max_pixels {options['max_pixels'] or 0}")
    if "max_side" in options:
        parts.append(f"max_side {options['max_side'] or 'none'}")
    if "prior_stride" in options:
        parts.append(f"prior_stride {options['prior_stride']}")
    if options.get("test_rotations", 1) != 1:
        parts.append(f"test_rotations {options['test_rotations']}")
    for key in ("rotation_gate", "rotation_margin"):
        if options.get(key) is not None:
            parts.append(f"{key} {options[key]}")
    if "mode_seeking" in options:
        seek = options["mode_seeking"]
        parts.append("mode seeking off" if seek is None else f"mode seeking {seek[0]},{seek[1]}")
    return f"{name} ({', '.join(parts)})" if parts else name


def merge_results(old: dict, new: dict) -> dict:
    """Add ``new``'s models to ``old`` (results of :func:`run_benchmarks` with the same settings).

    Raises:
        ValueError: when the benchmark settings differ (numbers would not be comparable).
    """
    keys = [k for k in FULL] + ["quick", "benchmarks"]
    diff = [k for k in keys if old["settings"].get(k) != new["settings"].get(k)]
    if diff:
        raise ValueError(f"cannot append: benchmark settings differ in {diff}; rerun all models or drop --append")
    merged = {"settings": new["settings"], "models": {**old["models"], **new["models"]}}
    if RECORD_KEY in new:
        merged[RECORD_KEY] = merge_records(old.get(RECORD_KEY), new[RECORD_KEY])
    return merged


def _pct(x: Optional[float]) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{100 * x:.1f}"


def _px(x: Optional[float]) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{x:.2f}"


def write_markdown(results: dict) -> str:
    """Side-by-side markdown tables (one row per model)."""
    models = results["models"]
    s = results["settings"]
    lines = []
    if any("castle" in r for r in models.values()):
        lines += [f"**ViSP Castle-simu, TAP-Vid protocol** (first mode, 256×256, {len(s['castle_frames'])} frames, "
                  f"{s['castle_points']} queries; AJ, δ, OA in %, AD in px)", "",
                  "| model | AJ oracle | AJ honest | δ_avg | δ_avg gap 1–5 | δ_avg gap 16+ | OA honest | AD |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for name, r in models.items():
            c = r.get("castle")
            if c:
                lines.append(f"| {name} | {_pct(c['aj_oracle'])} | {_pct(c['aj_honest'])} | {_pct(c['delta_avg'])} | "
                             f"{_pct(c.get('delta_avg_gap1-5'))} | {_pct(c.get('delta_avg_gap16+'))} | {_pct(c['oa_honest'])} | {_px(c['ad'])} |")
        lines.append("")
    pair_cols = []
    if any("motorcycle" in r for r in models.values()):
        pair_cols.append(("motorcycle", None, "Motorcycle"))
    if any("stress" in r for r in models.values()):
        pair_cols += [("stress", "homography", "Homography"), ("stress", "nonrigid", "Non-rigid")]
    if any("rotation" in r for r in models.values()):
        pair_cols.append(("rotation", None, "Rotation+zoom"))
    if pair_cols:
        ms = s.get("motorcycle_size", ["?", "?"])
        lines += [f"**Image pairs with exact ground truth** (EPE in px, shares in %; Motorcycle at {ms[0]}×{ms[1]}, "
                  f"errors in original 500×741 pixels; stress set at {s.get('stress_size')}×{s.get('stress_size')})", ""]
        head = "| model | " + " | ".join(f"{t} EPE | {t} <1px | {t} δ_avg" for _, _, t in pair_cols) + " | total s |"
        lines += [head, "|---|" + "---:|" * (3 * len(pair_cols) + 1)]
        for name, r in models.items():
            cells = []
            for key, sub, _ in pair_cols:
                v = r.get(key, {})
                v = v.get(sub, {}) if sub else v
                cells += [_px(v.get("epe")), _pct(v.get("within_1")), _pct(v.get("delta_avg"))]
            lines.append(f"| {name} | " + " | ".join(cells) + f" | {r.get('seconds', 0):.0f} |")
        lines.append("")
    lines.append(f"Settings: {'quick' if s.get('quick') else 'full'}; {s.get('machine', '')}.")
    return "\n".join(lines) + "\n"

"""The benchmark of articulation estimation on rendered MuJoCo scenes (:mod:`.rendered_pairs`): every
method through the same pipeline, paper-style table.

A method is a registry name (``doduo.load(name)``: its dense ``flow`` gives the correspondences)
or ``"oracle"`` (the true flow, a sanity check of the pipeline). For each sample the source
pixels of the moving part (true mask, stride grid) are matched, lifted with both depth maps and
fitted (:func:`doduo.articulation.articulation_from_flow`). Scores (:mod:`.metrics`): Angle
(deg), Pos (m, revolute), State (deg or m), Dist (m, over all lifted pairs of the part). A failed
fit counts as a static prediction: Angle 90, State = |true state|, Pos = distance from the part's
centroid to the true axis.
"""
from __future__ import annotations

import time
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from .estimate import articulation_from_flow
from .joints import Joint
from .lifting import flow_targets, grid_pixels, lift_correspondences
from .errors import axis_position_error, correspondence_distance, joint_errors
from .rigid import DEFAULT_THRESHOLD
from .rendered_pairs import ArticulationSample, true_flow

FlowFn = Callable[[ArticulationSample], np.ndarray]


def method_flow(name: str, device: str = "cpu", **options) -> FlowFn:
    """A function ``sample -> flow [2, H, W]`` for a registry name or ``"oracle"``."""
    if name == "oracle":
        return true_flow
    import doduo

    model = doduo.load(name, device=device, **options)

    def flow(sample: ArticulationSample) -> np.ndarray:
        return model.flow(sample.src_rgb, sample.dst_rgb)[0].detach().cpu().numpy()  # [2, H, W]

    return flow


def _failure(sample: ArticulationSample, p_src: Optional[np.ndarray]) -> dict:
    gt = sample.joint
    static = Joint("static", np.zeros(3), np.zeros(3), 0.0)
    out = joint_errors(static, gt)
    if gt.type == "revolute" and p_src is not None and len(p_src):
        out["pos"] = axis_position_error(p_src.mean(0), gt.axis, gt.pivot, gt.axis)
    return out


def evaluate_sample(sample: ArticulationSample, flow: np.ndarray, joint: str = "known", stride: int = 2,
                    threshold: float = DEFAULT_THRESHOLD, seed: int = 0, auto_mask: bool = False) -> dict:
    """Score one sample given a method's flow ``[2, H, W]``.

    Args:
        joint: ``"known"`` (fit the true joint type, as in the paper) or ``"auto"`` (model selection).
        auto_mask: discover the moving part instead of using the true source mask.

    Returns:
        dict with kind, type, angle, pos, state, dist, type_ok, failed, inliers, pairs.
    """
    gt = sample.joint
    valid = (sample.src_depth > 0) & sample.mask
    src_px = grid_pixels(valid.shape, valid, stride)
    pairs = lift_correspondences(src_px, flow_targets(flow, src_px), sample.src_depth, sample.dst_depth, sample.intrinsics)
    row = {"kind": sample.kind, "type": gt.type, "pairs": len(pairs), "failed": False, "inliers": 0,
           "dist": correspondence_distance(pairs.p_src, pairs.p_dst, gt) if len(pairs) else None}
    try:
        res = articulation_from_flow(flow, sample.src_depth, sample.dst_depth, sample.intrinsics,
                                     mask=None if auto_mask else sample.mask, joint=gt.type if joint == "known" else joint,
                                     stride=stride, threshold=threshold, seed=seed)
        row.update(joint_errors(res.joint, gt), inliers=res.joint.num_inliers, predicted=res.joint.type)
        if res.joint.type == "static" and gt.type == "revolute":
            row["pos"] = _failure(sample, pairs.p_src)["pos"]
    except ValueError:  # too few points / inliers, or a degenerate motion for the requested joint
        row.update(_failure(sample, pairs.p_src), failed=True, predicted="failed", type_ok=False)
    return row


def run_method(flow_fn: FlowFn, samples: Sequence[ArticulationSample], progress: bool = False, **kwargs) -> list:
    """Rows of :func:`evaluate_sample` for every sample (with the flow time in seconds)."""
    rows = []
    for i, s in enumerate(samples):
        t0 = time.perf_counter()
        flow = flow_fn(s)
        dt = time.perf_counter() - t0
        rows.append({**evaluate_sample(s, flow, **kwargs), "flow_s": dt})
        if progress:
            print(f"  [{i + 1}/{len(samples)}] {s.kind}: angle {rows[-1]['angle']:.2f} flow {dt:.2f}s", flush=True)
    return rows


def _mean(rows: list, key: str, reduce=np.mean) -> Optional[float]:
    vals = [r[key] for r in rows if r.get(key) is not None]
    return float(reduce(vals)) if vals else None


def summarize(rows: list) -> dict:
    """Means per joint type (``revolute``, ``prismatic``) and per object kind."""
    out = {}
    groups = {t: [r for r in rows if r["type"] == t] for t in ("revolute", "prismatic")}
    groups.update({k: [r for r in rows if r["kind"] == k] for k in sorted({r["kind"] for r in rows})})
    for name, rs in groups.items():
        if rs:
            out[name] = {"n": len(rs), "failed": sum(r["failed"] for r in rs), "type_acc": _mean(
                [{"t": float(r.get("type_ok", False))} for r in rs], "t"),
                **{k: _mean(rs, k) for k in ("angle", "pos", "state", "dist", "flow_s")},
                **{f"{k}_median": _mean(rs, k, np.median) for k in ("angle", "pos", "state", "dist")}}
    return out


def _fmt(v: Optional[float], digits: int) -> str:
    return "-" if v is None else f"{v:.{digits}f}"


def format_tables(summaries: dict, header: Optional[str] = None) -> str:
    """Markdown tables (paper format) from ``{method: summarize(rows)}``, after an optional ``header`` line."""
    lines = [header, ""] if header else []
    lines += ["Revolute joints (cabinet door, laptop lid): mean errors", "",
             "| Method | Angle (deg) | Pos (m) | State (deg) | Dist (m) | Failed | n |", "|---|---|---|---|---|---|---|"]
    summaries = {m: s for m, s in summaries.items() if "skipped" not in s}
    for m, s in summaries.items():
        r = s.get("revolute")
        if r:
            lines.append(f"| {m} | {_fmt(r['angle'], 2)} | {_fmt(r['pos'], 3)} | {_fmt(r['state'], 2)} | {_fmt(r['dist'], 3)} | {r['failed']} | {r['n']} |")
    lines += ["", "Prismatic joints (drawer): mean errors", "",
              "| Method | Angle (deg) | State (m) | Dist (m) | Failed | n |", "|---|---|---|---|---|---|"]
    for m, s in summaries.items():
        r = s.get("prismatic")
        if r:
            lines.append(f"| {m} | {_fmt(r['angle'], 2)} | {_fmt(r['state'], 3)} | {_fmt(r['dist'], 3)} | {r['failed']} | {r['n']} |")
    lines += ["", "Medians (revolute | prismatic): Angle (deg), Pos (m), State (deg), Dist (m) | Angle (deg), State (m), Dist (m)", "",
              "| Method | Angle | Pos | State | Dist | Angle | State | Dist |", "|---|---|---|---|---|---|---|---|"]
    for m, s in summaries.items():
        r, p = s.get("revolute", {}), s.get("prismatic", {})
        lines.append(f"| {m} | {_fmt(r.get('angle_median'), 2)} | {_fmt(r.get('pos_median'), 3)} | {_fmt(r.get('state_median'), 2)} | "
                     f"{_fmt(r.get('dist_median'), 3)} | {_fmt(p.get('angle_median'), 2)} | {_fmt(p.get('state_median'), 3)} | "
                     f"{_fmt(p.get('dist_median'), 3)} |")
    lines += ["", "Per object kind: Angle (deg) / State (deg or m) / Dist (m) / joint-type accuracy / flow time (s)", "",
              "| Method | " + " | ".join(k for k in ("cabinet", "laptop", "drawer")) + " |", "|---|---|---|---|"]
    for m, s in summaries.items():
        cells = []
        for k in ("cabinet", "laptop", "drawer"):
            r = s.get(k)
            d = 3 if k == "drawer" else 2
            cells.append("-" if not r else f"{_fmt(r['angle'], 2)} / {_fmt(r['state'], d)} / {_fmt(r['dist'], 3)} / "
                         f"{_fmt(r['type_acc'], 2)} / {_fmt(r['flow_s'], 2)}")
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def run_benchmark(methods: Sequence[str], n: int = 30, seed: int = 0, size: int = 256, device: str = "cpu",
                  skip_missing: bool = True, progress: bool = False, options: Optional[Mapping[str, dict]] = None,
                  **kwargs) -> tuple[dict, dict]:
    """Render ``n`` seeded MuJoCo samples (:func:`doduo.articulation.rendered_pairs.make_samples`) and
    evaluate every method on the same samples.

    Args:
        methods: registry names, weights files or ``"oracle"``.
        skip_missing: a method that cannot be loaded is reported and skipped instead of raising.
        options: further :func:`doduo.load` options per method name (e.g. ``{"doduo": {"bf16": True}}``).
        **kwargs: :func:`evaluate_sample` options (joint, stride, threshold, auto_mask, seed).

    Returns:
        ``summaries`` {method: :func:`summarize` output} and ``rows`` {method: per-sample rows};
        skipped methods appear in ``summaries`` as ``{"skipped": reason}``.
    """
    from ..eval.harness import run_methods
    from .rendered_pairs import make_samples

    samples = make_samples(n, seed=seed, size=(size, size))

    def evaluate(name: str, fn: FlowFn) -> list:
        if progress:
            print(f"{name}:", flush=True)
        return run_method(fn, samples, progress=progress, **kwargs)

    skip = (FileNotFoundError, KeyError, RuntimeError, ImportError, ValueError) if skip_missing else ()
    runs = run_methods(methods, evaluate, device=device, options=options, load=method_flow, skip=skip)
    summaries = {r.name: {"skipped": r.skipped} if r.skipped else summarize(r.result) for r in runs}
    return summaries, {r.name: r.result for r in runs if not r.skipped}

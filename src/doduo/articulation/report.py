"""Benchmark report files: settings, engine, summaries and per-sample rows; merging a re-run.

A report is the JSON that ``doduo eval articulation --json`` writes::

    {"engine": {"engine": "MuJoCo 4.0.1", "gl_backend": "egl"}, "settings": {n, seed, size, joint, ...},
     "weights": {method: {"file", "sha256"}}, "summaries": {method: ...}, "rows": {method: [...]}, "args": {...},
     "record": {...}}

(``weights`` covers the methods whose weights are a file: ``doduo``'s bundled file or a path; ``record`` is the
block every benchmark report carries, :mod:`doduo.eval.record`.)

Re-running some methods with the same settings and merging (``--merge OLD.json``) replaces their
rows in the old report and keeps the others, so one method (e.g. new default weights) can be
re-measured alone; the samples depend only on the settings, so the merged table stays comparable.
"""
from __future__ import annotations

from typing import Optional, Sequence

from ..eval.record import RECORD_KEY, data_entry, make_record, merge_records
from ..sim.backend import current_backend
from ..sim.engine import engine_version

SETTINGS = ("n", "seed", "size", "joint", "auto_mask", "stride", "threshold")


def engine_info() -> dict:
    """The engine and its version, and the OpenGL backend that rendered the scenes."""
    return {"engine": engine_version(), "gl_backend": current_backend()}


def weights_info(methods: Sequence[str]) -> dict:
    """``{method: {"file", "sha256"}}`` for ``doduo`` (the bundled default weights) and methods given as files."""
    from ..eval.fingerprint import file_sha256
    from ..pretrained import weights_file

    out = {}
    for m in methods:
        path = weights_file(m)
        if path is not None:
            out[m] = {"file": path.name, "sha256": file_sha256(path)}
    return out


def make_report(summaries: dict, rows: dict, settings: dict, args: Optional[dict] = None,
                argv: Optional[Sequence[str]] = None) -> dict:
    """A report dict (see the module docstring); ``settings`` must hold every key of :data:`SETTINGS`
    (and may hold ``device``, recorded in the :mod:`doduo.eval.record` block; ``argv``: the command's words)."""
    missing = [k for k in SETTINGS if k not in settings]
    if missing:
        raise ValueError(f"report settings lack {', '.join(missing)}")
    methods = [m for m, s in summaries.items() if "skipped" not in s]
    return {"engine": engine_info(), "settings": {k: settings[k] for k in SETTINGS},
            "weights": weights_info(methods), "summaries": summaries, "rows": rows, "args": args or {},
            RECORD_KEY: articulation_record(methods, settings, argv)}


def articulation_record(methods: Sequence[str], settings: dict, argv: Optional[Sequence[str]] = None) -> dict:
    """The record block of a report: the scenes are rendered from the settings (no file, so no data sha256)."""
    scenes = (f"doduo.articulation.rendered_pairs.make_samples ({engine_version()}; n {settings['n']}, "
              f"seed {settings['seed']}, {settings['size']} px)")
    return make_record("articulation", methods, {"rendered-pairs": data_entry(scenes)}, device=settings.get("device", "cpu"),
                       argv=argv)


def merge_reports(old: dict, new: dict) -> dict:
    """``old`` with ``new``'s methods added or replaced (in ``old``'s order, new ones appended).

    Raises:
        ValueError: the two reports were made with other settings or another engine version.
    """
    for key in ("settings", "engine"):
        if key not in old:
            raise ValueError(f"cannot merge: the old report has no {key!r} (made before MuJoCo scenes?); re-run all methods")
    diff = [k for k in SETTINGS if old["settings"].get(k) != new["settings"].get(k)]
    if diff:
        raise ValueError("cannot merge reports with other settings: " + ", ".join(
            f"{k} {old['settings'].get(k)!r} vs {new['settings'].get(k)!r}" for k in diff))
    if old["engine"]["engine"] != new["engine"]["engine"]:
        raise ValueError(f"cannot merge reports rendered by {old['engine']['engine']} and {new['engine']['engine']}")
    summaries = {**old["summaries"], **new["summaries"]}
    rows = {**old.get("rows", {}), **new.get("rows", {})}
    weights = {**old.get("weights", {}), **new.get("weights", {})}
    merged = {**old, "weights": weights, "summaries": summaries, "rows": rows,
              "args": {**old.get("args", {}), "merged": old.get("args", {}).get("merged", []) + [new.get("args", {})]}}
    if RECORD_KEY in new:
        merged[RECORD_KEY] = merge_records(old.get(RECORD_KEY), new[RECORD_KEY])
    return merged


def header(report: dict) -> str:
    """One line naming the engine and the settings, for the top of the Markdown tables."""
    s, e = report["settings"], report["engine"]
    mask = "discovered moving part" if s["auto_mask"] else "true moving-part mask"
    joint = "true joint type" if s["joint"] == "known" else f"joint {s['joint']}"
    return (f"Scenes: {e['engine']} (offscreen rendering MUJOCO_GL={e['gl_backend']}); {s['n']} pairs, seed {s['seed']}, "
            f"{s['size']} x {s['size']} px, {mask}, {joint}, stride {s['stride']}, threshold {s['threshold']} m")

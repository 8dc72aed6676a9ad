"""Merge ``doduo eval manipulation`` JSON reports into one Markdown results file (the docs table).

Later reports replace earlier ones model by model, so a re-run of one model (``--methods doduo``) is
merged into the full table; every report must use the same episodes (seed, count, image size, budget).

    python benchmarks/manipulation/make_table.py benchmarks/manipulation/manipulation.json \\
        benchmarks/manipulation/manipulation_doduo.json --out benchmarks/manipulation/results.md
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

NAMES = {"cloth": "Cloth", "plush": "Plush", "peg": "Peg Insertion"}
ORDER = ["doduo", "dinov2-softargmax", "dis", "zero", "oracle"]
SAME = ("episodes", "seed", "size", "max_iters", "engine")


def merge(reports: list[dict]) -> dict:
    """One report with the union of the models (later reports win); raises if the episodes differ."""
    base = reports[0]
    results: dict = {}
    for rep in reports:
        for key in SAME:
            if rep["settings"].get(key) != base["settings"].get(key):
                raise ValueError(f"reports differ in {key}: {rep['settings'].get(key)} vs {base['settings'].get(key)}")
        for model, per_task in rep["results"].items():
            results.setdefault(model, {}).update(per_task)
    return {"settings": base["settings"], "results": results}


def _mean(values) -> float:
    values = list(values)
    return sum(values) / len(values) if values else float("nan")


def cell_errors(entry: dict) -> str:
    """``start -> end cm, N actions, S s`` averaged over the episodes of one model and task."""
    runs = entry["runs"]
    key = "position" if "position" in runs[0]["initial"] else "chamfer"
    a = _mean(r["initial"][key] for r in runs) * 100
    b = _mean(r["final"][key] for r in runs) * 100
    n = _mean(r["iterations"] for r in runs)
    s = _mean(r["seconds"] for r in runs)
    return f"{a:.2f} -> {b:.2f} cm, {n:.1f} actions, {s:.0f} s"


def tables(report: dict) -> str:
    """Markdown: the success table and the error / actions / time table."""
    tasks = [t for t in ("cloth", "plush", "peg") if all(t in v for v in report["results"].values())]
    models = sorted(report["results"], key=lambda m: ORDER.index(m) if m in ORDER else len(ORDER))
    head = "| Method | " + " | ".join(NAMES[t] for t in tasks) + " |\n" + "|---" * (len(tasks) + 1) + "|\n"
    succ = head + "".join(f"| {m} | " + " | ".join(f"{report['results'][m][t]['successes']}/{report['results'][m][t]['episodes']}"
                                                 for t in tasks) + " |\n" for m in models)
    err = head + "".join(f"| {m} | " + " | ".join(cell_errors(report["results"][m][t]) for t in tasks) + " |\n" for m in models)
    s = report["settings"]
    return (f"Engine: {s['engine']}; {s['episodes']} episodes per task (seeds {s['seed']}..{s['seed'] + s['episodes'] - 1}), "
            f"{s['size']} x {s['size']} images, at most {s['max_iters']} actions.\n\n{succ}\n"
            f"Mean error at the start and at the end (Chamfer for cloth and plush, peg position), mean actions, "
            f"mean wall time per episode:\n\n{err}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("reports", nargs="+", type=Path, help="JSON reports, later ones replace earlier ones per model")
    ap.add_argument("--out", type=Path, default=None, help="write the Markdown here (default: print only)")
    args = ap.parse_args()
    text = tables(merge([json.loads(p.read_text()) for p in args.reports if p.exists()]))
    print(text)
    if args.out:
        args.out.write_text(text)


if __name__ == "__main__":
    main()

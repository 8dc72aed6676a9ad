"""The before/after table of the note and docs from before_after.py's files (nothing is measured here).

Usage: python benchmarks/network_size/table.py > benchmarks/network_size/before_after.md
"""
from __future__ import annotations

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent


def load(name: str):
    p = HERE / f"{name}.json"
    return json.loads(p.read_text())["result"] if p.is_file() else None


def flow_rows(r: dict) -> dict:
    m = r["models"]["doduo"] if "doduo" in r["models"] else next(iter(r["models"].values()))
    c, mo, st = m["castle"], m["motorcycle"], m["stress"]
    return {"Castle δ_avg / AD": f"{100 * c['delta_avg']:.1f} % / {c['ad']:.1f} px",
            "Castle δ_avg beyond 15 frames": f"{100 * c['delta_avg_gap16+']:.1f} %",
            "Motorcycle EPE / δ_avg": f"{mo['epe']:.2f} px / {100 * mo['delta_avg']:.1f} %",
            "stress homography / non-rigid δ_avg": f"{100 * st['homography']['delta_avg']:.1f} / {100 * st['nonrigid']['delta_avg']:.1f} %"}


def articulation_rows(r: dict) -> dict:
    s = r["summaries"]["doduo"] if "doduo" in r["summaries"] else next(iter(r["summaries"].values()))
    rev, pri = s["revolute"], s["prismatic"]
    return {"articulation (30 pairs): hinge / slide axis error, mean (median)":
            f"{rev['angle']:.2f}° ({rev['angle_median']:.2f}°) / {pri['angle']:.2f}° ({pri['angle_median']:.2f}°)",
            "articulation: hinge state error, mean": f"{rev['state']:.2f}°"}


def manipulation_rows(r: dict) -> dict:
    res = r["results"]["doduo"]
    return {"manipulation cloth / plush / peg": " / ".join(f"{res[t]['successes']} of {res[t]['episodes']}" for t in ("cloth", "plush", "peg"))}


def main() -> None:
    rows: dict = {}
    for bench, fn in (("flow", flow_rows), ("articulation", articulation_rows), ("manipulation", manipulation_rows)):
        for variant in ("before", "after"):
            r = load(f"{bench}_{variant}")
            if r is not None:
                for k, v in fn(r).items():
                    rows.setdefault(k, {})[variant] = v
    print("| benchmark | before (network at the input size, prior_stride 8) | after (network at 256 px, prior_stride 16) |")
    print("|---|---|---|")
    for k, v in rows.items():
        print(f"| {k} | {v.get('before', '–')} | {v.get('after', '–')} |")


if __name__ == "__main__":
    main()

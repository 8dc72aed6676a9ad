"""The ablations table: the columns taken from each row's ``doduo eval flow`` scores, and the Markdown table."""
from __future__ import annotations

from typing import Optional

from ablation_rows import ROW_NAMES

COLUMNS = (
    ("Castle δ_avg", "castle", None, "delta_avg", 100.0, "%", True),
    ("Castle AD", "castle", None, "ad", 1.0, "px", False),
    ("Motorcycle EPE", "motorcycle", None, "epe", 1.0, "px", False),
    ("stress homography δ_avg", "stress", "homography", "delta_avg", 100.0, "%", True),
    ("stress non-rigid δ_avg", "stress", "nonrigid", "delta_avg", 100.0, "%", True),
)


def metric(res: dict, col: tuple) -> Optional[float]:
    """The value of column ``col`` (of :data:`COLUMNS`) in one row's ``doduo eval flow`` scores, scaled; None if absent."""
    _, bench, sub, key, scale, _, _ = col
    v = res.get(bench, {})
    v = v.get(sub, {}) if sub else v
    x = v.get(key)
    return None if x is None else float(x) * scale


def fmt(x: Optional[float]) -> str:
    """A table cell: two decimals, a dash for a missing or NaN value."""
    return "–" if x is None or x != x else f"{x:.2f}"


def markdown(doc: dict) -> str:
    """The results table (δ in %, AD / EPE in px) with each row's budget, time and switch."""
    s, rows = doc["settings"], doc["rows"]
    base = rows.get("paper", {}).get("metrics")
    lines = [f"# Table 2 ablations on this project's data ({s['steps']} steps, "
             f"{'quick' if s['quick'] else 'full'} benchmarks)", "",
             f"Last command: `{doc['command']}` (each row's own in results.json, `runner_command`)", "",
             f"Every trained row: {s['steps']} steps from `{s['init'] or 'scratch'}`, seed {s['seed']}, device "
             f"{s['device']}, shared overrides `{' '.join(s['common_overrides'] + s['extra_overrides'])}`. "
             "δ_avg in %, AD and EPE in px. \"better than paper\" counts the metrics on which the row beats the "
             "`paper` row (the paper's claim for every Table 2 switch: the full model is better, 0/5).", "",
             "| row | " + " | ".join(f"{c[0]} ({c[5]}) {'↑' if c[6] else '↓'}" for c in COLUMNS)
             + " | better than paper | steps | s/step | train wall s | eval wall s |",
             "|---|" + "---:|" * (len(COLUMNS) + 5)]
    for name in ROW_NAMES:
        r = rows.get(name)
        if r is None:
            continue
        m = r["metrics"]
        better = "—"
        if base and name not in ("paper", "init"):
            wins = [(m[c[0]] > base[c[0]]) if c[6] else (m[c[0]] < base[c[0]]) for c in COLUMNS
                    if m.get(c[0]) is not None and base.get(c[0]) is not None]
            better = f"{sum(wins)}/{len(wins)}"
        lines.append(f"| {name}: {r['label']} | " + " | ".join(fmt(m.get(c[0])) for c in COLUMNS)
                     + f" | {better} | {r['trained_steps']} | {fmt(r.get('median_step_seconds'))} | "
                     f"{r['train_seconds']:.0f} | {fmt(r.get('eval_wall_seconds'))} |")
    lines += ["", "Rows (train command, then the switch relative to `paper`):", ""]
    for name in ROW_NAMES:
        r = rows.get(name)
        if r is not None and r.get("train_command"):
            lines.append(f"* `{name}`: switch `{r['switch']}`  \n  `{r['train_command']}`")
    any_bench = next(iter(rows.values()), {}).get("benchmark_settings", {})
    if any_bench:
        lines += ["", f"Benchmarks: `doduo eval flow{' --quick' if s['quick'] else ''}` "
                  f"({any_bench.get('machine', '')})."]
    return "\n".join(lines) + "\n"

#!/usr/bin/env bash
# Re-measure only the doduo row (e.g. after new default weights) on the same seeded episodes, and re-merge the table.
# Usage: bash benchmarks/manipulation/run_doduo.sh   (from the repository root; about 20-30 min on the shared 2-core CPU)
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=benchmarks/manipulation
export OMP_NUM_THREADS=1
nice -n 19 .venv/bin/doduo eval manipulation --task all --episodes 10 --methods doduo \
    --json "$OUT/manipulation_doduo.json" > "$OUT/manipulation_doduo.log" 2>&1
.venv/bin/python "$OUT/make_table.py" "$OUT/manipulation.json" "$OUT/manipulation_doduo.json" --out "$OUT/results.md"

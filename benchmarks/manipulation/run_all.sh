#!/usr/bin/env bash
# The measured MuJoCo manipulation table (docs/manipulation.md): every baseline, then the doduo row, then the merge.
# Usage: bash benchmarks/manipulation/run_all.sh   (from the repository root; CPU, single-threaded, niced)
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=benchmarks/manipulation
export OMP_NUM_THREADS=1
nice -n 19 .venv/bin/doduo eval manipulation --task all --episodes 10 --methods oracle zero dis dinov2-softargmax \
    --json "$OUT/manipulation.json" > "$OUT/manipulation.log" 2>&1
nice -n 19 .venv/bin/doduo eval manipulation --task all --episodes 10 --methods doduo \
    --json "$OUT/manipulation_doduo.json" > "$OUT/manipulation_doduo.log" 2>&1
.venv/bin/python "$OUT/make_table.py" "$OUT/manipulation.json" "$OUT/manipulation_doduo.json" --out "$OUT/results.md"

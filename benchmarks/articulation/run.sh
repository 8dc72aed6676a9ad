#!/bin/sh
# Re-measures docs/articulation.md's tables on the MuJoCo scenes (CPU only; 2 cores shared with other jobs here).
# From a fresh clone: `make setup` first (Mesa's EGL/OSMesa libraries and mujoco; see scripts/setup.sh).
set -e
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
D=benchmarks/articulation
B="doduo eval articulation --n 30 --seed 0 --threads 1"
# the baselines and the oracle, then the doduo row merged into the same report (the 30 pairs depend only on the seed)
$B --methods oracle zero dis dinov2-softargmax --progress --json $D/bench.json --markdown $D/bench.md
# re-run this line alone to re-measure the default doduo weights (replaces the doduo row of bench.json / bench.md)
$B --methods doduo --merge $D/bench.json --json $D/bench.json --markdown $D/bench.md
# model selection and moving-part discovery
$B --methods oracle dis doduo --joint auto --auto-mask --json $D/auto.json --markdown $D/auto.md

#!/usr/bin/env bash
# The project benchmarks run once with the gated test-time rotations that the rule chose (docs/training.md,
# "Gated test-time rotations"; selection: ../selection_gate.json), now the default's, against the previous
# default (--test-rotations 1). Run on 2026-12-24 in this order; about 30 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/rotation/gate
PATH=.venv/bin:$PATH
export OMP_NUM_THREADS=1
# flow benchmarks: Castle (TAP-Vid protocol), Motorcycle, the relit stress sets, rotation-and-zoom
doduo eval flow --methods doduo --test-rotations 1 --threads 2 --json $D/flow_plain.json --markdown $D/flow_plain.md --quiet
doduo eval flow --methods doduo --threads 2 --json $D/flow_gated.json --markdown $D/flow_gated.md --quiet
# articulation (the benchmark's settings: benchmarks/articulation/run.sh)
doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --test-rotations 1 --json $D/articulation_plain.json --markdown $D/articulation_plain.md
doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --json $D/articulation_gated.json --markdown $D/articulation_gated.md
# manipulation (the benchmark's settings: benchmarks/manipulation/run_doduo.sh)
doduo eval manipulation --task all --episodes 10 --methods doduo --test-rotations 1 --json $D/manipulation_plain.json > $D/manipulation_plain.log 2>&1
doduo eval manipulation --task all --episodes 10 --methods doduo --json $D/manipulation_gated.json > $D/manipulation_gated.log 2>&1

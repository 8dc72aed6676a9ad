#!/usr/bin/env bash
# The moderate-roll rule's pick (docs/training.md, "A moderate-roll selection set"; selection:
# ../selection_gate_moderate.json) run once on the project benchmarks; the default's figures beside it:
# ../gate/*_gated.* (the same code and weights, gate 0.1, margin 0.1). 2026-12-24, about 15 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/rotation/gate_moderate
PATH=.venv/bin:$PATH
export OMP_NUM_THREADS=1
G=(--test-rotations 8 --rotation-gate 0.2 --rotation-margin 0.05)
doduo eval flow --methods doduo "${G[@]}" --threads 2 --json $D/flow.json --markdown $D/flow.md --quiet
doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo "${G[@]}" --json $D/articulation.json --markdown $D/articulation.md
doduo eval manipulation --task all --episodes 10 --methods doduo "${G[@]}" --json $D/manipulation.json > $D/manipulation.log 2>&1
OMP_NUM_THREADS=1 python benchmarks/heldout/aloe.py --methods doduo > $D/aloe.log  # run after the default was changed

#!/usr/bin/env bash
# The finer margins' pick (docs/training.md, "Finer margins"; selection: ../selection_gate_margins.json) run once on
# the flow benchmarks, beside the default's figures in ../gate/flow_gated.md; 2026-12-24, about 4 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/rotation/gate_margin
OMP_NUM_THREADS=1 .venv/bin/doduo eval flow --methods doduo --test-rotations 4 --rotation-gate 0.1 --rotation-margin 0.025 \
    --threads 2 --json $D/flow.json --markdown $D/flow.md --quiet

#!/usr/bin/env bash
# Gating the local update (docs/training.md, "Gating the local update"; its rule written before any candidate was
# scored), as run on 2026-12-25: two updaters' final weights at gates of 0.25 and 0.5 cells, scored (selection sets
# and the model card's checks) and chosen by the rule; 16 min on two threads. Needs
# runs/default_updater_balanced_full/model.safetensors (benchmarks/training/default_updater_balanced/commands.sh) and
# runs/default_updater_still/model.safetensors (benchmarks/training/default_updater_still/commands.sh).
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/updater_gate
OMP_NUM_THREADS=2 .venv/bin/python $D/select_updater_gate.py runs/default_updater_balanced_full/model.safetensors \
    runs/default_updater_still/model.safetensors --gates 0.25 0.5 --reference benchmarks/training/mode_seeking/scores_6_8.json \
    --json $D/scores.json > $D/scores.log 2>&1

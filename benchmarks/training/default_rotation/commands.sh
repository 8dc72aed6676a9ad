#!/usr/bin/env bash
# Issue 23, item 2: the wide-motion run and its scoring, as run on 2026-12-24 (the rule: docs/training.md,
# "Wide motion for training", written before the run started). About 55 min + 20 min on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_rotation
.venv/bin/doduo train run configs/default_rotation.yaml
.venv/bin/python $D/score.py runs/default_rotation/snapshots/step_000500.safetensors runs/default_rotation/snapshots/step_001000.safetensors \
    runs/default_rotation/model.safetensors --json $D/scores.json | tee $D/scores.log

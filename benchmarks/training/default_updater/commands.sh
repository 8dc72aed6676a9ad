#!/usr/bin/env bash
# The learned local update (docs/training.md, "A learned local update"; its rule written before the run), as run on
# 2026-12-25: the run, stopped with SIGTERM at step 1596 of 3000 (resumable: add --resume), and its two snapshots
# scored on the selection set with the network alone (the rule's candidates, steps 1000/2000/3000, were not reached
# or not scored as shipped).
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_updater
PATH=.venv/bin:$PATH
doduo train run configs/default_updater.yaml > /tmp/default_updater.log 2>&1 &  # stopped: kill -TERM at step 1596
wait
for s in 000500 001000; do
  OMP_NUM_THREADS=1 python benchmarks/training/mode_seeking/select_mode_seeking.py --plain \
      --weights runs/default_updater/snapshots/step_$s.safetensors --json $D/selection_step_$s.json > $D/selection_step_$s.log
done
cp runs/default_updater/metrics.csv $D/metrics.csv
cp runs/default_updater/config.yaml $D/config.resolved.yaml
cp runs/default_updater/inputs.json $D/inputs.json

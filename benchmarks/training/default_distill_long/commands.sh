#!/usr/bin/env bash
# The long distillation run (docs/training.md, "A long distillation run"; its rule written before the run), as run
# on 2026-12-24: the run (2000 steps, one thread, about 75 min beside other work), then the rule's candidates scored
# (score.py --rule network, about 10 min on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_distill_long
PATH=.venv/bin:$PATH
doduo train run configs/default_distill_long.yaml > /tmp/default_distill_long.log 2>&1  # this session: stopped (SIGTERM) at step 311 and resumed with `--resume threads=2`
S=runs/default_distill_long/snapshots
python benchmarks/training/default_rotation/score.py --rule network $S/step_000500.safetensors $S/step_001000.safetensors \
    $S/step_001500.safetensors runs/default_distill_long/model.safetensors --json $D/scores.json | tee $D/scores.log
cp runs/default_distill_long/metrics.csv $D/metrics.csv
cp runs/default_distill_long/config.yaml $D/config.resolved.yaml
cp runs/default_distill_long/inputs.json $D/inputs.json

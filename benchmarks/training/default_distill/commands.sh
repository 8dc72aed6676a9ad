#!/usr/bin/env bash
# Distillation isolated against a control (docs/training.md, "Self-training on real video", "Isolated, against a
# control"; written before the runs), as run on 2026-12-24: the two runs side by side (one core each, about 18 min),
# then both runs' step-300 snapshots and final weights scored (about 9 min on 2 cores).
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_distill
PATH=.venv/bin:$PATH
doduo train run configs/default_distill_only.yaml > /tmp/default_distill_only.log 2>&1 &
doduo train run configs/default_distill_control.yaml > /tmp/default_distill_control.log 2>&1 &
wait
python benchmarks/training/default_rotation/score.py \
    runs/default_distill_only/snapshots/step_000300.safetensors runs/default_distill_control/snapshots/step_000300.safetensors \
    runs/default_distill_only/model.safetensors runs/default_distill_control/model.safetensors \
    --json $D/scores.json | tee $D/scores.log
for r in default_distill_only default_distill_control; do cp runs/$r/metrics.csv $D/metrics_$r.csv; cp runs/$r/config.yaml $D/config_$r.resolved.yaml; done

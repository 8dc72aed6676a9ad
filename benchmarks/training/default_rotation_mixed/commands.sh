#!/usr/bin/env bash
# Issue 23, item 2, second round (the rule: docs/training.md, "Wide motion, mixed with ordinary motion", written
# before these runs started), as run on 2026-12-24: the two mixed runs side by side (one core each, about 35 and
# 50 min), the distillation run at low priority, then the scoring of the first two runs' candidates (about 15 min).
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_rotation_mixed
PATH=.venv/bin:$PATH
doduo train run configs/default_rotation_mixed.yaml > /tmp/default_rotation_mixed.log 2>&1 &
doduo train run configs/default_rotation_mixed_from_shipped.yaml > /tmp/default_rotation_mixed_from_shipped.log 2>&1 &
nice -n 19 doduo train run configs/default_distill.yaml > /tmp/default_distill.log 2>&1 &
wait %1 %2
M=runs/default_rotation_mixed S=runs/default_rotation_mixed_from_shipped
python benchmarks/training/default_rotation/score.py --network-slack 0.01 \
    benchmarks/training/default_rotation/candidate_step1500.safetensors \
    $M/snapshots/step_000400.safetensors $M/model.safetensors \
    $S/snapshots/step_000400.safetensors $S/snapshots/step_000800.safetensors $S/model.safetensors \
    --json $D/scores.json | tee $D/scores.log
wait
# the distillation run's candidates (its rule: "scored afterwards, against the network shipped by then": the default
# then had gate 0.2, margin 0.05, so "as shipped" uses them for every row of this file), about 5 min
python benchmarks/training/default_rotation/score.py --network-slack 0.01 runs/default_distill/snapshots/step_000500.safetensors \
    runs/default_distill/model.safetensors --json $D/scores_distill.json | tee $D/scores_distill.log
# for information only (no choice rests on it): the networks alone of the shipped weights and of the distillation run's final
for pair in shipped=src/doduo/weights/doduo_dinov2s14.safetensors distill_final=runs/default_distill/model.safetensors; do
  OMP_NUM_THREADS=1 doduo eval flow --only castle motorcycle stress --methods doduo --model "${pair#*=}" --refine none --threads 2 \
      --json "$D/network_alone_${pair%%=*}.json" --markdown "$D/network_alone_${pair%%=*}.md" --quiet
done

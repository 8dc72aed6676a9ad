#!/usr/bin/env bash
# The learned local update with a surface-balanced flow loss (docs/training.md, "The local update with a
# surface-balanced loss"; its rule and its continuation's written before each run), as run on 2026-12-25: each run,
# then its candidates scored by score.py --rule network against the shipped default's scores of
# benchmarks/training/mode_seeking/scores_6_8.json (same code for the shipped default, same host). The step-500
# snapshots were scored while their run went on. Needs runs/default_updater/model.safetensors (the first run's init),
# made by benchmarks/training/default_updater/commands.sh.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_updater_balanced
PATH=.venv/bin:$PATH
R=benchmarks/training/mode_seeking/scores_6_8.json
for run in default_updater_balanced default_updater_balanced_full; do
  doduo train run configs/$run.yaml > /tmp/$run.log 2>&1
  suffix=${run#default_updater_balanced}
  OMP_NUM_THREADS=1 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
      runs/$run/snapshots/step_000500.safetensors --json $D/scores${suffix}_step_000500.json > $D/scores${suffix}_step_000500.log 2>&1
  OMP_NUM_THREADS=2 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
      runs/$run/model.safetensors --json $D/scores${suffix}_final.json > $D/scores${suffix}_final.log 2>&1
  cp runs/$run/metrics.csv $D/metrics$suffix.csv
  cp runs/$run/config.yaml $D/config$suffix.resolved.yaml
  cp runs/$run/inputs.json $D/inputs$suffix.json
done
# the second continuation (configs/default_updater_balanced_long.yaml, its rule written before the run): the run,
# its step-500 and step-1000 snapshots scored while it went on (one thread), its final weights after it
run=default_updater_balanced_long
doduo train run configs/$run.yaml > /tmp/$run.log 2>&1
for step in 000500 001000; do
  OMP_NUM_THREADS=1 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
      runs/$run/snapshots/step_$step.safetensors --json $D/scores_long_step_$step.json > $D/scores_long_step_$step.log 2>&1
done
OMP_NUM_THREADS=2 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
    runs/$run/model.safetensors --json $D/scores_long_final.json > $D/scores_long_final.log 2>&1
cp runs/$run/metrics.csv $D/metrics_long.csv
cp runs/$run/config.yaml $D/config_long.resolved.yaml
cp runs/$run/inputs.json $D/inputs_long.json

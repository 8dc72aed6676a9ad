#!/usr/bin/env bash
# The local update near zero motion (docs/training.md, "The local update near zero motion"; its rule written before
# the run), as run on 2026-12-25: the run (24 min on two threads), the model card's sanity checks of its two
# candidates (the step-500 snapshot's while the run went on, one thread), then both scored by score.py --rule network
# against the shipped default's scores of benchmarks/training/mode_seeking/scores_6_8.json. Needs
# runs/default_updater_balanced_full/model.safetensors, made by benchmarks/training/default_updater_balanced/commands.sh.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_updater_still
PATH=.venv/bin:$PATH
run=default_updater_still
doduo train run configs/$run.yaml > /tmp/$run.log 2>&1
S=runs/$run/snapshots/step_000500.safetensors
OMP_NUM_THREADS=1 python benchmarks/training/card_checks.py $S --json $D/card_checks_step_000500.json > $D/card_checks_step_000500.log 2>&1
python benchmarks/training/card_checks.py runs/$run/model.safetensors --json $D/card_checks_final.json > $D/card_checks_final.log 2>&1
OMP_NUM_THREADS=2 python benchmarks/training/default_rotation/score.py --rule network \
    --reference benchmarks/training/mode_seeking/scores_6_8.json $S runs/$run/model.safetensors --json $D/scores.json > $D/scores.log 2>&1
cp runs/$run/metrics.csv $D/metrics.csv
cp runs/$run/config.yaml $D/config.resolved.yaml
cp runs/$run/inputs.json $D/inputs.json
OMP_NUM_THREADS=2 python $D/near_zero.py runs/default_updater/model.safetensors runs/default_updater_balanced_full/model.safetensors \
    runs/$run/model.safetensors --json $D/near_zero.json > $D/near_zero.log  # a diagnostic, after the rule had decided

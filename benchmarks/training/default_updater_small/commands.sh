#!/usr/bin/env bash
# The learned local update continued with small-layer pairs (docs/training.md, "The local update with small objects";
# its rule written before the run), as run on 2026-12-25: the run, then the rule's candidates scored by
# score.py --rule network against the shipped default's scores of benchmarks/training/mode_seeking/scores_6_8.json
# (same code for the shipped default, same host). Needs runs/default_updater/model.safetensors (its init), made by
# benchmarks/training/default_updater/commands.sh.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_updater_small
PATH=.venv/bin:$PATH
R=benchmarks/training/mode_seeking/scores_6_8.json
doduo train run configs/default_updater_small.yaml > /tmp/default_updater_small.log 2>&1
for s in 000500 001000; do  # scored while the run went on (as each snapshot appeared)
  OMP_NUM_THREADS=1 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
      runs/default_updater_small/snapshots/step_$s.safetensors --json $D/scores_step_$s.json > $D/scores_step_$s.log 2>&1
done
OMP_NUM_THREADS=2 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
    runs/default_updater_small/model.safetensors --json $D/scores_final.json > $D/scores_final.log 2>&1
cp runs/default_updater_small/metrics.csv $D/metrics.csv
cp runs/default_updater_small/config.yaml $D/config.resolved.yaml
cp runs/default_updater_small/inputs.json $D/inputs.json

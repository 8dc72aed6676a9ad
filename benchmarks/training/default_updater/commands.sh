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
# resumed later in the session, at low priority beside the clean-clone CI run
nice -n 19 doduo train run configs/default_updater.yaml --resume > /tmp/default_updater_resume.log 2>&1
for s in 000500 001000; do
  OMP_NUM_THREADS=1 python benchmarks/training/mode_seeking/select_mode_seeking.py --plain \
      --weights runs/default_updater/snapshots/step_$s.safetensors --json $D/selection_step_$s.json > $D/selection_step_$s.log
done
cp runs/default_updater/metrics.csv $D/metrics.csv
cp runs/default_updater/config.yaml $D/config.resolved.yaml
cp runs/default_updater/inputs.json $D/inputs.json
# the rule's remaining candidates (step 1000 already fails its network-alone condition above), against the shipped
# default's scores of benchmarks/training/mode_seeking/scores_6_8.json (same code for the shipped default, same host)
R=benchmarks/training/mode_seeking/scores_6_8.json
OMP_NUM_THREADS=1 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
    runs/default_updater/snapshots/step_002000.safetensors --json $D/scores_step_002000.json > $D/scores_step_002000.log 2>&1
OMP_NUM_THREADS=2 python benchmarks/training/default_rotation/score.py --rule network --reference $R \
    runs/default_updater/model.safetensors --json $D/scores_final.json > $D/scores_final.log 2>&1
cp runs/default_updater/metrics.csv $D/metrics.csv

#!/usr/bin/env bash
# Distillation with small objects (docs/training.md, "Distillation with small objects"; its rule written before the
# run), as run on 2026-12-24: the run (1500 steps, two threads), then the rule's candidates scored (score.py --rule
# network, with the small-object set).
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_distill_small
PATH=.venv/bin:$PATH
doduo train run configs/default_distill_small.yaml > /tmp/default_distill_small.log 2>&1
S=runs/default_distill_small/snapshots
python benchmarks/training/default_rotation/score.py --rule network $S/step_000500.safetensors $S/step_001000.safetensors \
    runs/default_distill_small/model.safetensors --json $D/scores.json | tee $D/scores.log
cp runs/default_distill_small/metrics.csv $D/metrics.csv
cp runs/default_distill_small/config.yaml $D/config.resolved.yaml
cp runs/default_distill_small/inputs.json $D/inputs.json
# no candidate passes the rule (scores.log); the small objects as shipped and as the network alone
python benchmarks/training/small_objects.py runs/default_distill_small/model.safetensors \
    runs/default_distill_small/snapshots/step_000500.safetensors --json $D/small_objects.json > $D/small_objects.log
# why the refined default does not follow the network alone there: variants of the DIS stage (information only)
python benchmarks/refinement/small_objects.py --json benchmarks/refinement/small_objects.json > benchmarks/refinement/small_objects.log
# (the run above was stopped by a time limit after its first seven variants, which its log holds; the JSON is of an
# earlier complete run of those seven, same figures); the peak guards:
python benchmarks/refinement/small_objects.py --only "peak guard" --json benchmarks/refinement/small_objects_peak.json \
    > benchmarks/refinement/small_objects_peak.log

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
# the model card's sanity checks, the shipped network beside the selected one (before the release)
python benchmarks/training/card_checks.py src/doduo/weights/doduo_dinov2s14.safetensors runs/default_distill_long/model.safetensors \
    --json $D/card_checks.json | tee $D/card_checks.log
# the candidate released into the working tree (9550 steps were in its init, run E's step 1000), its calibration refitted
doduo train release runs/default_distill_long -o /tmp/new.safetensors --steps-before 9550
cp /tmp/new.safetensors src/doduo/weights/doduo_dinov2s14.safetensors && cp /tmp/new.json src/doduo/weights/doduo_dinov2s14.json
python benchmarks/confidence/calibrate.py --models doduo+dis --threads 2
python benchmarks/confidence/calibrate.py --models doduo --threads 1 &  # beside the benchmarks below, on the other core
# its benchmarks (as after a release: flow, manipulation, articulation, pictures), the held-out checks
export OMP_NUM_THREADS=1
sh benchmarks/training/measure_shipped.sh $D   # bench_shipped.* renamed candidate_flow.*; the others copied to candidate_*
python benchmarks/heldout/aloe.py --methods doduo > $D/candidate_aloe.log 2>&1
python benchmarks/rotation/castle_by_angle.py --json $D/candidate_castle_by_angle.json > $D/candidate_castle_by_angle.log
wait
# the peg regression checked on 30 further episodes, the shipped default from a worktree of the commit before the release
doduo eval manipulation --task peg --episodes 30 --seed 10 --methods doduo --json $D/candidate_peg_seeds10-39.json
git worktree add /tmp/shipped HEAD
(cd /tmp && PYTHONPATH=/tmp/shipped/src python -m doduo eval manipulation --task peg --episodes 30 --seed 10 --methods doduo \
    --json "$OLDPWD/$D/shipped_peg_seeds10-39.json")
# not shipped: the shipped weights, calibration, reports and pictures restored
git checkout -- src/doduo/weights benchmarks/confidence/calibrate.json benchmarks/manipulation benchmarks/articulation docs/images
python $D/peg_flow.py runs/default_distill_long/model.safetensors > $D/peg_flow.log

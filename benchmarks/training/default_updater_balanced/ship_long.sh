#!/usr/bin/env bash
# The second continuation's selected candidate (its step-500 snapshot: the only one within every selection
# condition) through the shipping conditions of "A learned local update" (docs/training.md): the model card's sanity
# checks, the release into the working tree, the 480x848 speed beside DIS (quiet machine), the calibration refitted,
# the flow benchmarks (default and network alone), articulation, manipulation, peg on seeds 10-39 (two processes).
# Usage: SNAP=runs/default_updater_balanced_long/snapshots/step_000500.safetensors bash THIS   (about an hour)
# As run on 2026-12-25 it was stopped by hand after the checks, which the candidate failed (docs/training.md); it
# now stops there by itself (card_checks.py --require) and restores nothing, since nothing is released before.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_updater_balanced
PATH=.venv/bin:$PATH
RUN=${RUN:-runs/default_updater_balanced_long}
SNAP=${SNAP:-}
C=${SNAP:-$RUN/model.safetensors}
python benchmarks/training/card_checks.py src/doduo/weights/doduo_dinov2s14.safetensors $C --json $D/long_card_checks.json --require \
    > $D/long_card_checks.log 2>&1
if [ -n "$SNAP" ]; then doduo train release $RUN --snapshot $SNAP -o /tmp/new.safetensors; else doduo train release $RUN -o /tmp/new.safetensors; fi
cp /tmp/new.safetensors src/doduo/weights/doduo_dinov2s14.safetensors && cp /tmp/new.json src/doduo/weights/doduo_dinov2s14.json
(uptime; python benchmarks/performance/bench_speed.py --sizes 480x848 --contenders default dis --rounds 3 --json $D/long_speed.json; uptime) \
    > $D/long_speed.log 2>&1
python benchmarks/confidence/calibrate.py --models doduo+dis --threads 2 > $D/long_calibrate.log 2>&1
export OMP_NUM_THREADS=1
(doduo eval flow --methods doduo --threads 1 --json $D/long_flow.json --markdown $D/long_flow.md --quiet
 doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --json $D/long_articulation.json --markdown $D/long_articulation.md \
     > $D/long_articulation.log 2>&1
 doduo eval flow --methods doduo --refine none --threads 1 --json $D/long_flow_network_alone.json --markdown $D/long_flow_network_alone.md --quiet) &
(doduo eval manipulation --task all --episodes 10 --methods doduo --threads 1 --quiet --json $D/long_manipulation.json > $D/long_manipulation.log 2>&1
 doduo eval manipulation --task peg --episodes 30 --seed 10 --methods doduo --threads 1 --quiet --json $D/long_peg_seeds10-39.json \
     > $D/long_peg_seeds10-39.log 2>&1) &
wait

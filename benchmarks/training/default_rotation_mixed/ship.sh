#!/usr/bin/env bash
# After the rule selected a network and it was released as the bundled weights (`doduo train release`, command in
# scores.log's note): its confidence calibration refitted, then the project benchmarks run once with it. The
# previous default's figures: benchmarks/rotation/gate/*_gated.* (the same code with the previous weights).
# Usage: bash ship.sh PREVIOUS_WEIGHTS.safetensors   (the previous bundled file, for the network-alone rows)
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/default_rotation_mixed
OLD=$1
NEW=src/doduo/weights/doduo_dinov2s14.safetensors
PATH=.venv/bin:$PATH
export OMP_NUM_THREADS=1
python benchmarks/confidence/calibrate.py --models doduo+dis --threads 1 > $D/calibrate_default.log 2>&1
python benchmarks/confidence/calibrate.py --models doduo --threads 1 > $D/calibrate_network.log 2>&1 &  # the network alone's, ~40 min
doduo eval flow --methods doduo --threads 1 --json $D/flow.json --markdown $D/flow.md --quiet
doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --json $D/articulation.json --markdown $D/articulation.md
doduo eval manipulation --task all --episodes 10 --methods doduo --json $D/manipulation.json > $D/manipulation.log 2>&1
python benchmarks/heldout/aloe.py --methods doduo > $D/aloe.log 2>&1
# the networks alone, old and new, as weights files (same settings; occlusion figures then use the generic calibration)
doduo eval flow --methods doduo --model "$OLD" --refine none --threads 1 --json $D/flow_network_before.json --markdown $D/flow_network_before.md --quiet
doduo eval flow --methods doduo --model $NEW --refine none --threads 1 --json $D/flow_network_after.json --markdown $D/flow_network_after.md --quiet
wait

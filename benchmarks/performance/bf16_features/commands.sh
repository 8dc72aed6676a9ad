#!/usr/bin/env bash
# The refined default's CNN encoder and transformer in bfloat16 (bf16="features", what "auto" runs where bf16 is
# native) against float32: every project benchmark, both precisions, on a CPU with native bf16 (docs/performance.md,
# "bf16 features"). From the repository root; about 30 min on two cores.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/performance/bf16_features
PATH=.venv/bin:$PATH
uptime | tee "$D/uptime.log"
# the selection set, small objects, Castle, Motorcycle, relit stress, rotation and zoom: both in one process
python benchmarks/performance/bf16_features.py --json "$D/accuracy.json" > "$D/accuracy.log" 2>&1
# how far the default's tracks of vtest.avi move (added after the first run of this file; run alone for tracks.*)
python benchmarks/performance/bf16_features.py --tracks /usr/share/doc/opencv-doc/examples/data/vtest.avi \
    --json "$D/tracks.json" > "$D/tracks.log" 2>&1
for mode in off features; do
  # manipulation: the benchmark's episodes (seeds 0-9) and the peg's 30 further ones (seeds 10-39)
  OMP_NUM_THREADS=1 doduo eval manipulation --task all --episodes 10 --methods doduo --bf16 $mode --threads 1 --quiet \
      --json "$D/manipulation_$mode.json" > "$D/manipulation_$mode.log" 2>&1
  OMP_NUM_THREADS=1 doduo eval manipulation --task peg --episodes 30 --seed 10 --methods doduo --bf16 $mode --threads 1 \
      --quiet --json "$D/peg_seeds10-39_$mode.json" > "$D/peg_seeds10-39_$mode.log" 2>&1
  # articulation: the doduo row of benchmarks/articulation/run.sh
  OMP_NUM_THREADS=1 doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --bf16 $mode \
      --json "$D/articulation_$mode.json" --markdown "$D/articulation_$mode.md" > "$D/articulation_$mode.log" 2>&1
done
uptime | tee -a "$D/uptime.log"

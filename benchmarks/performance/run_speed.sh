#!/usr/bin/env bash
# The speed figures of the README and docs/performance.md, in one quiet run (nothing else on the machine):
# the side-by-side table (bench_speed.py), then `make demo`'s inference on one thread and
# `doduo track --grid 10 --max-frames 24` of vtest.avi (768x576) with the default and with it in float32 throughout
# (--bf16 off: the default itself on a CPU without native bfloat16), alternated.
# Usage: bash benchmarks/performance/run_speed.sh   (from the repository root; about 15 min on 2 cores)
set -euo pipefail
cd "$(dirname "$0")/../.."
D=benchmarks/performance
uptime | tee $D/speed.log
.venv/bin/python $D/bench_speed.py --json $D/speed.json | tee -a $D/speed.log
VTEST=/usr/share/doc/opencv-doc/examples/data/vtest.avi
for round in 1 2; do
  echo "round $round: make demo's command, one thread" | tee -a $D/speed.log
  .venv/bin/doduo match examples/motorcycle_left.png examples/motorcycle_right.png -o /tmp/doduo_demo_speed --threads 1 2>&1 \
    | grep -E "running|inference took" | tee -a $D/speed.log
  for precision in "" "--bf16 off"; do
    echo "round $round: doduo track --grid 10 --max-frames 24 $precision (wall seconds, model load included)" | tee -a $D/speed.log
    # shellcheck disable=SC2086  # $precision: options, split on purpose
    /usr/bin/time -f "%e s wall" .venv/bin/doduo track $VTEST --query-frame 0 --grid 10 --max-frames 24 $precision \
      -o /tmp/doduo_track_speed --overlay none --quiet 2>&1 | tail -1 | tee -a $D/speed.log
  done
done
uptime | tee -a $D/speed.log

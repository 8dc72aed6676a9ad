#!/usr/bin/env bash
# `doduo track --grid 10 --max-frames 24` of vtest.avi (768x576), wall seconds (imports and model load included),
# for git worktrees of earlier commits beside the working tree, alternated, ROUNDS rounds; best round kept by the reader.
# Usage: bash benchmarks/performance/track_ab.sh OUT.log WORKTREE... (each WORKTREE a checkout whose src/ is used)
set -euo pipefail
cd "$(dirname "$0")/../.."
LOG=$1; shift
VTEST=/usr/share/doc/opencv-doc/examples/data/vtest.avi
ROUNDS=${ROUNDS:-2}
uptime | tee "$LOG"
for round in $(seq 1 "$ROUNDS"); do
  for tree in "$@" "$PWD"; do
    rev=$(git -C "$tree" rev-parse --short HEAD)$( [ "$tree" = "$PWD" ] && ! git diff --quiet && echo "+changes" || true)
    t=$( { PYTHONPATH="$tree/src" /usr/bin/time -f "%e" .venv/bin/python -m doduo track $VTEST --query-frame 0 --grid 10 \
          --max-frames 24 -o /tmp/doduo_track_ab_$round --overlay none --quiet >/dev/null; } 2>&1 | tail -1)
    echo "round $round: $rev ($tree): $t s wall" | tee -a "$LOG"
  done
done
uptime | tee -a "$LOG"

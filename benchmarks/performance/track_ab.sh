#!/usr/bin/env bash
# `doduo track --grid 10 --max-frames 24` of vtest.avi (768x576), wall seconds (imports and model load included),
# for git worktrees of earlier commits beside the working tree, alternated, ROUNDS rounds; best round kept by the reader.
# Usage: bash benchmarks/performance/track_ab.sh OUT.log WORKTREE... (each WORKTREE a checkout whose src/ is used)
# VARIANTS="|--bf16 off" also runs the working tree with each '|'-separated set of extra options (default: none).
set -euo pipefail
cd "$(dirname "$0")/../.."
LOG=$1; shift
VTEST=/usr/share/doc/opencv-doc/examples/data/vtest.avi
ROUNDS=${ROUNDS:-2}
IFS='|' read -r -a VARIANT_LIST <<< "${VARIANTS:-}"
[ ${#VARIANT_LIST[@]} -eq 0 ] && VARIANT_LIST=("")
uptime | tee "$LOG"
for round in $(seq 1 "$ROUNDS"); do
  for run in "${@/%/::}" "${VARIANT_LIST[@]/#/$PWD::}"; do
    tree=${run%%::*}; extra=${run#*::}
    rev=$(git -C "$tree" rev-parse --short HEAD)$( [ "$tree" = "$PWD" ] && ! git diff --quiet && echo "+changes" || true)
    # shellcheck disable=SC2086  # $extra: options, split on purpose
    t=$( { PYTHONPATH="$tree/src" /usr/bin/time -f "%e" .venv/bin/python -m doduo track $VTEST --query-frame 0 --grid 10 \
          --max-frames 24 -o /tmp/doduo_track_ab_$round --overlay none --quiet $extra >/dev/null; } 2>&1 | tail -1)
    echo "round $round: $rev${extra:+ $extra} ($tree): $t s wall" | tee -a "$LOG"
  done
done
uptime | tee -a "$LOG"

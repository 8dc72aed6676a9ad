#!/bin/sh
# The exact commands that produced src/doduo/weights/doduo_dinov2s14.safetensors (stage 3, CPU, 2 shared cores).
# From a fresh clone: `make setup` first (installs the Debian packages: opencv-doc, visp-images-data and the
# wallpaper collections, and .venv/). Stages 1 and 2 are ../default/commands.sh (~53 min here).
set -e
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
[ -f runs/default_stage2/model.safetensors ] || { sh docs/training/default/commands.sh; }
doduo train configs/default_mixed.yaml            # stage 3; `--resume` continues after a stop
# the fixed selection rule over the final weights and every snapshot (held-out photos only)
doduo train-validate runs/default_mixed/snapshots/*.safetensors runs/default_mixed/model.safetensors \
    --json docs/training/default_mixed/validation.json
cp runs/default_mixed/model.safetensors src/doduo/weights/doduo_dinov2s14.safetensors   # the selected one
cp runs/default_mixed/model.json src/doduo/weights/doduo_dinov2s14.json
doduo eval benchmarks --model doduo zero dis farneback dinov2-softargmax --json docs/training/default_mixed/bench.json \
    --markdown docs/training/default_mixed/bench.md

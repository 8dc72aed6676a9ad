#!/bin/sh
# The exact commands that produced src/doduo/weights/doduo_dinov2s14.safetensors (CPU, 2 shared cores).
# Debian packages: opencv-doc, visp-images-data (training videos / image sequences).
set -e
export OMP_NUM_THREADS=1
doduo train cache configs/default.yaml                 # DINOv2 tokens + built-in segments, 325 crops (15 min here)
doduo train run configs/default.yaml                       # stage 1: 800 steps (22.5 min here)
doduo train run configs/default_stage2.yaml                # stage 2: 1000 more steps from stage 1 (30 min here)
cp runs/default_stage2/model.safetensors src/doduo/weights/doduo_dinov2s14.safetensors
doduo eval flow --methods zero dinov2-softargmax runs/default/model.safetensors runs/default_stage2/model.safetensors \
    --only castle motorcycle --json bench.json --markdown bench.md

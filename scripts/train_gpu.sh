#!/usr/bin/env bash
# One prepared GPU job for the default model's config (issue: "a GPU when one is available").
#   scripts/train_gpu.sh [CONFIG] [SECONDS]      (defaults: configs/default_mixed.yaml, 480)
# 1) a 1-minute smoke run (20 steps) that must finish and export weights;
# 2) the config itself on CUDA (fp16 autocast + GradScaler, bigger batch), stopped with SIGTERM after
#    SECONDS (the trainer checkpoints on SIGTERM) and exported; a later call resumes the same run.
# Weights, logs and metrics go to $OUT (the device tool's result folder) or ./out/gpu.
# The project never needs a GPU: every step here also runs on the CPU with device=cpu.
set -euo pipefail
cd "$(dirname "$0")/.."
CONFIG=${1:-configs/default_mixed.yaml}
SECONDS_BUDGET=${2:-480}
OUT=${OUT:-out/gpu}
PY=${PY:-.venv/bin/python}
mkdir -p "$OUT"
"$PY" - <<'PY'
import torch
assert torch.cuda.is_available(), "no CUDA device: run the CPU config instead (doduo train run CONFIG)"
print("cuda:", torch.cuda.get_device_name(0), "torch", torch.__version__, flush=True)
PY
GPU_OVERRIDES="device=cuda amp=auto threads=0 data.batch_size=16 data.num_workers=8 model.prior_bf16=false progress=false"
# 1) smoke: must finish in about a minute
timeout 120 "$PY" -m doduo train run "$CONFIG" $GPU_OVERRIDES optim.steps=20 optim.warmup_steps=2 log_every=5 \
    snapshot_every=0 out_dir=runs/gpu_smoke 2>&1 | tee "$OUT/smoke.log"
cp runs/gpu_smoke/metrics.csv "$OUT/smoke_metrics.csv"
# 2) the run, resumable: stop after the budget with SIGTERM (a checkpoint is written), then export
RESUME=""
[ -f runs/gpu_main/last.pt ] && RESUME="--resume"
timeout -s TERM "$SECONDS_BUDGET" "$PY" -m doduo train run "$CONFIG" $GPU_OVERRIDES out_dir=runs/gpu_main $RESUME \
    2>&1 | tee "$OUT/train.log" || true
"$PY" -m doduo train release runs/gpu_main -o "$OUT/model.safetensors"
cp runs/gpu_main/metrics.csv runs/gpu_main/config.yaml "$OUT/"
"$PY" -m doduo train validate "$OUT/model.safetensors" --json "$OUT/validation.json" || true

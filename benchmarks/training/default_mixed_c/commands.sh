#!/bin/sh
# Stage 3 run C of the default model (CPU, 2 shared cores): continue the previous default (run B's final
# weights, 5300 steps) with a new seed; then the fixed selection rule, export, benchmarks.
# From a fresh clone: run ../default_mixed/commands.sh up to run B first (it makes runs/default_mixed_b).
set -e
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
D=benchmarks/training/default_mixed_c
# configs/default_mixed_c.yaml inits from the shipped file of commit 7d73766 = runs/default_mixed_b/model.safetensors
# (same tensors); this session: started with optim.steps 2500, stopped at step 826 and resumed with 1750:
#   doduo train configs/default_mixed_c.yaml --resume --allow-config-change
doduo train configs/default_mixed_c.yaml model.init=runs/default_mixed_b/model.safetensors
# the fixed selection rule (docs/training.md, "Model selection") over the incumbent and run C's files
doduo train-validate runs/default_stage2/model.safetensors runs/default_mixed_b/model.safetensors \
    runs/default_mixed_c/snapshots/*.safetensors runs/default_mixed_c/model.safetensors dis farneback zero \
    --json $D/validation.json
cp runs/default_mixed_c/metrics.csv $D/metrics_c.csv
python benchmarks/training/plot_curve.py $D/validation.json -o $D/curve.png

#!/bin/sh
# Stage 4 run D of the default model (CPU, 2 shared cores): run C's final weights (the default of commit b0627a8)
# plus the learned convex upsampler; then the fixed selection rule, release, benchmarks, applications.
# From a fresh clone: git show b0627a8:src/doduo/weights/doduo_dinov2s14.safetensors > runs/init_c.safetensors
# (or run ../default_mixed_c/commands.sh first and use runs/default_mixed_c/model.safetensors).
set -e
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
D=benchmarks/training/default_mixed_d
doduo train run configs/default_mixed_d.yaml model.init=runs/init_c.safetensors
# the fixed selection rule (docs/training.md, "Model selection") over the incumbent and run D's files
doduo train validate runs/default_mixed_d/snapshots/step_00*.safetensors runs/default_mixed_d/model.safetensors \
    runs/init_c.safetensors --json $D/validation.json
# ship the selected weights (run D's final): 7050 steps were in its init
doduo train release runs/default_mixed_d -o src/doduo/weights/doduo_dinov2s14.safetensors --steps-before 7050
cp runs/default_mixed_d/metrics.csv $D/metrics_d.csv
cp runs/default_mixed_d/config.yaml $D/config.yaml
python benchmarks/training/plot_curve.py benchmarks/training/default_mixed_c/validation.json \
    benchmarks/training/default_mixed_c/validation_final.json $D/validation.json -o $D/curve.png
# the shipped model's benchmarks, the applications' doduo rows (MuJoCo) and the README pictures
sh benchmarks/training/measure_shipped.sh $D

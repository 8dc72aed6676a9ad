#!/bin/sh
# Stage 4 run E of the default model (CPU, 2 shared cores): continues run D's final weights (the default of
# commit 7e7f430); then the fixed selection rule, release, benchmarks, applications.
# From a fresh clone: git show 7e7f430:src/doduo/weights/doduo_dinov2s14.safetensors > runs/init_d.safetensors
# (or run ../default_mixed_d/commands.sh first and use runs/default_mixed_d/model.safetensors).
set -e
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
D=benchmarks/training/default_mixed_e
doduo train run configs/default_mixed_e.yaml model.init=runs/init_d.safetensors
# the fixed selection rule (docs/training.md, "Model selection") over the incumbent (run D final, scored in
# ../default_mixed_d/validation.json and copied into validation.json here) and run E's files; this session scored
# them in three batches while run E ran (steps 200-400, 600-800, then 1000 and the final weights) and merged the JSON
doduo train validate runs/default_mixed_e/snapshots/step_000*.safetensors runs/default_mixed_e/snapshots/step_001000.safetensors \
    runs/default_mixed_e/model.safetensors runs/default_mixed_d/model.safetensors --json $D/validation.json
# ship the selected weights (run E's step-1000 snapshot): 8550 steps were in its init
doduo train release runs/default_mixed_e --snapshot runs/default_mixed_e/snapshots/step_001000.safetensors \
    -o src/doduo/weights/doduo_dinov2s14.safetensors --steps-before 8550
cp runs/default_mixed_e/metrics.csv $D/metrics_e.csv
cp runs/default_mixed_e/config.yaml $D/config.yaml
python benchmarks/training/plot_curve.py benchmarks/training/default_mixed_c/validation.json \
    benchmarks/training/default_mixed_c/validation_final.json benchmarks/training/default_mixed_d/validation.json \
    $D/validation.json -o $D/curve.png
# the shipped model's benchmarks, the applications' doduo rows (MuJoCo) and the README pictures
sh benchmarks/training/measure_shipped.sh $D

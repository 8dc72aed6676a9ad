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
#   doduo train run configs/default_mixed_c.yaml --resume --allow-config-change
doduo train run configs/default_mixed_c.yaml model.init=runs/default_mixed_b/model.safetensors
# the fixed selection rule (docs/training.md, "Model selection") over the incumbent and run C's files
# (this session: the snapshots while run C ran, then its final weights)
doduo train validate runs/default_stage2/model.safetensors runs/default_mixed_b/model.safetensors \
    runs/default_mixed_c/snapshots/step_000*.safetensors runs/default_mixed_c/snapshots/step_001[0-5]*.safetensors \
    dis farneback zero --json $D/validation.json
doduo train validate runs/default_mixed_c/model.safetensors --json $D/validation_final.json
# ship the selected weights (run C's final): 5300 steps were in its init
doduo train release runs/default_mixed_c -o src/doduo/weights/doduo_dinov2s14.safetensors --steps-before 5300
cp runs/default_mixed_c/metrics.csv $D/metrics_c.csv
python benchmarks/training/plot_curve.py $D/validation.json $D/validation_final.json -o $D/curve.png
doduo eval flow --methods doduo --json $D/bench_shipped.json --markdown $D/bench_shipped.md
# the applications' doduo rows (MuJoCo) and the README pictures
doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --merge benchmarks/articulation/bench.json \
    --json benchmarks/articulation/bench.json --markdown benchmarks/articulation/bench.md
doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --joint auto --auto-mask \
    --merge benchmarks/articulation/auto.json --json benchmarks/articulation/auto.json --markdown benchmarks/articulation/auto.md
bash benchmarks/manipulation/run_doduo.sh
python scripts/make_pictures.py --only flow track articulation manipulation --threads 1

#!/bin/sh
# The exact commands that produced src/doduo/weights/doduo_dinov2s14.safetensors (stage 3, CPU, 2 shared cores).
# From a fresh clone: `make setup` first (installs the Debian packages: opencv-doc, visp-images-data and the
# wallpaper collections, and .venv/). Stages 1 and 2 are ../default/commands.sh (~53 min here).
set -e
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
D=benchmarks/training/default_mixed
[ -f runs/default_stage2/model.safetensors ] || sh benchmarks/training/default/commands.sh
# run A: 2400 steps from stage 2 (this session: stopped and resumed at steps 371 and 511, see the model card)
doduo train run configs/default_mixed.yaml            # `--resume` continues after a stop
# run B, on the other core once A has written its step-1500 snapshot: 2000 steps from it, new seed
doduo train run configs/default_mixed_b.yaml
# the fixed selection rule over both runs' final weights and snapshots (held-out photos only)
doduo train validate doduo runs/default_mixed/snapshots/*.safetensors runs/default_mixed/model.safetensors \
    runs/default_mixed_b/snapshots/*.safetensors runs/default_mixed_b/model.safetensors --json $D/validation.json
# ship the selected weights (B's final): 1800 + 1500 steps were in its init
doduo train release runs/default_mixed_b -o src/doduo/weights/doduo_dinov2s14.safetensors --steps-before 3300
cp runs/default_mixed/metrics.csv $D/metrics_a.csv; cp runs/default_mixed_b/metrics.csv $D/metrics_b.csv
doduo eval flow --methods doduo --json $D/bench_shipped.json --markdown $D/bench_shipped.md
doduo eval flow --methods zero dis farneback --json $D/bench_baselines.json --markdown $D/bench_baselines.md
doduo eval flow --methods runs/default_mixed/model.safetensors --json $D/bench_a.json --markdown $D/bench_a.md
python benchmarks/training/plot_curve.py $D/validation.json --origin doduo -o $D/curve.png
python scripts/make_pictures.py --threads 1
doduo eval manipulation --task all --episodes 10 --methods doduo --json $D/manipulation_doduo.json
doduo eval articulation --methods doduo --n 30 --seed 0 --json $D/articulation_doduo.json --markdown $D/articulation_doduo.md

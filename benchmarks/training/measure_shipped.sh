#!/bin/sh
# After new default weights are released: the flow benchmarks of the shipped model into DIR/bench_shipped.*,
# the applications' doduo rows (MuJoCo; merged into their reports) and the README pictures.
# Usage: sh benchmarks/training/measure_shipped.sh benchmarks/training/<run>   (from the repository root)
set -e
D=${1:?usage: measure_shipped.sh RESULTS_DIR}
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
doduo eval flow --methods doduo --json $D/bench_shipped.json --markdown $D/bench_shipped.md
bash benchmarks/manipulation/run_doduo.sh
B="doduo eval articulation --n 30 --seed 0 --threads 1"
$B --methods doduo --merge benchmarks/articulation/bench.json --json benchmarks/articulation/bench.json --markdown benchmarks/articulation/bench.md
$B --methods doduo --joint auto --auto-mask --merge benchmarks/articulation/auto.json --json benchmarks/articulation/auto.json \
    --markdown benchmarks/articulation/auto.md
python scripts/make_pictures.py --only flow track articulation manipulation --threads 1

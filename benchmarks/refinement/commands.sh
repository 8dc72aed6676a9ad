#!/bin/sh
# The refinement (doduo.load(refine="dis"), the default of `doduo`): selection of its settings on the
# selection set (no benchmark data), then the flow benchmarks of the default model, its network alone
# (--refine none) and the OpenCV baselines, in one table.
# Usage: sh benchmarks/refinement/commands.sh   (from the repository root)
set -e
D=benchmarks/refinement
export OMP_NUM_THREADS=1
PATH=.venv/bin:$PATH
python $D/select_refinement.py --json $D/selection.json | tee $D/selection.log
doduo eval flow --methods doduo dis farneback --json $D/bench.json --markdown $D/bench.md
doduo eval flow --methods doduo --refine none --append --json $D/bench.json --markdown $D/bench.md
# the default model's flow row again (bench_shipped.*), its application rows (MuJoCo) and the README pictures
sh benchmarks/training/measure_shipped.sh $D

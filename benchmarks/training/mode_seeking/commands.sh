#!/usr/bin/env bash
# Mode seeking on the cost volume (docs/training.md, "Mode seeking on the cost volume"; its rules written before each
# scoring), as run on 2026-12-25: the candidates on the selection set (network alone), the selected ones as shipped
# (score.py --rule network), then the shipping conditions for radius 6 / 8 steps, run with it as the default's setting
# (a DEFAULT_MODE_SEEKING = (6, 8) in doduo.pretrained, applied by build_default and load_as_default, commit
# dba6c7f): the calibration refitted, the project benchmarks, the applications. Three conditions failed; not shipped.
set -euo pipefail
cd "$(dirname "$0")/../../.."
D=benchmarks/training/mode_seeking
PATH=.venv/bin:$PATH
S=benchmarks/training/mode_seeking/select_mode_seeking.py
OMP_NUM_THREADS=1 python $S --json $D/selection_network_alone.json > $D/selection_network_alone.log
OMP_NUM_THREADS=1 python $S --extended --json $D/selection_extended.json > $D/selection_extended.log
OMP_NUM_THREADS=1 python $S --candidates --json $D/selection_candidates.json > $D/selection_candidates.log
W=src/doduo/weights/doduo_dinov2s14.safetensors
# (run before mode seeking became the default's, so "shipped" is the default without it)
OMP_NUM_THREADS=1 python benchmarks/training/default_rotation/score.py --rule network --mode-seeking 3 3 $W --json $D/scores.json > $D/scores.log
OMP_NUM_THREADS=2 python benchmarks/training/default_rotation/score.py --rule network --mode-seeking 6 8 $W --json $D/scores_6_8.json > $D/scores_6_8.log
# the shipping conditions, with mode seeking the default's: calibration, then the benchmarks (two processes, one core each)
python benchmarks/confidence/calibrate.py --models doduo+dis --threads 2 > $D/calibrate.log 2>&1
export OMP_NUM_THREADS=1
(doduo eval flow --methods doduo --threads 1 --json $D/flow.json --markdown $D/flow.md --quiet
 doduo eval flow --methods doduo --refine none --threads 1 --json $D/flow_network_alone.json --markdown $D/flow_network_alone.md --quiet
 doduo eval articulation --n 30 --seed 0 --threads 1 --methods doduo --json $D/articulation.json --markdown $D/articulation.md \
     > $D/articulation.log 2>&1) &
(doduo eval manipulation --task all --episodes 10 --methods doduo --threads 1 --quiet --json $D/manipulation.json > $D/manipulation.log 2>&1
 doduo eval manipulation --task peg --episodes 30 --seed 10 --methods doduo --threads 1 --quiet --json $D/peg_seeds10-39.json \
     > $D/peg_seeds10-39.log 2>&1) &
wait
# not shipped (rotation and zoom, peg seeds 10-39 and the articulation hinge axis failed their bounds): the setting
# and the shipped calibration restored
git checkout -- src/doduo/weights/calibration/doduo+dis.json benchmarks/confidence/calibrate.json

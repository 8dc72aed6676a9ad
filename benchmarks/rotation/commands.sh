#!/usr/bin/env bash
# The commands behind the files in this folder (issue 23), in the order they were run on 2026-12-22.
# The rule for N (docs/training.md, "Test-time rotations") was written before the first of them.
set -euo pipefail
cd "$(dirname "$0")/../.."
D=benchmarks/rotation
# 1. the rule's candidates with the per-pixel choice (the only one then): selection_pixel.json/.log
.venv/bin/python $D/select_test_rotations.py --choice pixel --json $D/selection_pixel.json
# 2. the same candidates with the whole-image choice (added to the rule after 1, before any benchmark): selection_image.json/.log
.venv/bin/python $D/select_test_rotations.py --choice image --json $D/selection_image.json
# 3. the rotation-and-zoom benchmark, once, with the chosen N (= 1: the default as it is), the network alone and baselines
.venv/bin/doduo eval flow --only rotation --methods zero dis doduo --json $D/rotation.json --markdown $D/rotation.md --quiet
.venv/bin/doduo eval flow --only rotation --methods doduo --refine none --json $D/rotation.json --markdown $D/rotation.md --merge $D/rotation.json --quiet
# 4. for information only (not chosen by the rule): the option at N = 8 on the same benchmark
.venv/bin/doduo eval flow --only rotation --methods doduo --test-rotations 8 --json $D/rotation.json --markdown $D/rotation.md --merge $D/rotation.json --quiet

"""The held-out Aloe check (aloe.py) for the default before and after its network got its own working size,
side by side in one run. Usage: python benchmarks/heldout/aloe_before_after.py > benchmarks/heldout/aloe_before_after.log"""
from __future__ import annotations

import sys
from pathlib import Path

import doduo
from doduo.eval.stereo import evaluate_motorcycle

sys.path.insert(0, str(Path(__file__).resolve().parent))
from aloe import load_aloe  # noqa: E402

SIZE = (384, 448)  # aloe.py's working size
data = load_aloe()
for label, opts in (("before (max_side None, prior_stride 8)", {"max_side": None, "prior_stride": 8}), ("after (shipped)", {})):
    r = evaluate_motorcycle(doduo.load(**opts), SIZE, data)
    print(f"{label}: EPE {r['epe']:.2f} px, delta_avg {100 * r['delta_avg']:.1f}, within 1/8 px "
          f"{100 * r['within_1']:.1f} / {100 * r['within_8']:.1f} %", flush=True)

"""fp32 vs bf16 autocast on CPU: time per training step and effect on the losses.

Same initial weights, same cached batches of the default config; each precision trains N steps from
the same start (interleaving the timed steps so machine load hits both alike).
Usage: OMP_NUM_THREADS=1 python benchmarks/training/bench_amp.py configs/default.yaml 8
"""
import copy
import sys
import time

import torch

from doduo.train import load_config
from doduo.train.trainer import Trainer

cfg = load_config(sys.argv[1], ["threads=1", "progress=false", "out_dir=/tmp/bench_amp"])
steps = int(sys.argv[2]) if len(sys.argv) > 2 else 8
torch.set_num_threads(1)
base = Trainer(cfg)
provider = base._provider()
from doduo.train.data import PairDataset  # noqa: E402
from torch.utils.data import default_collate  # noqa: E402

ds = PairDataset(base.clips, cfg.data, cfg.seed)
batches = [default_collate([ds[i * cfg.data.batch_size + j] for j in range(cfg.data.batch_size)]) for i in range(steps)]
runs = {}
for name, amp in (("fp32", None), ("bf16", torch.bfloat16)):
    t = copy.deepcopy(base)
    t.amp = amp
    opt, _ = t._optimizer()
    runs[name] = (t, opt, [], [])
for i, batch in enumerate(batches):
    for name, (t, opt, losses, times) in runs.items():
        start = time.perf_counter()
        terms = t._losses(t.net, provider, batch)
        opt.zero_grad()
        terms["loss"].backward()
        torch.nn.utils.clip_grad_norm_([p for p in t.net.parameters() if p.requires_grad], cfg.optim.grad_clip)
        opt.step()
        times.append(time.perf_counter() - start)
        losses.append({k: float(terms[k]) for k in ("loss", "photometric", "featuremetric", "distance_consistency")})
for name, (_, _, losses, times) in runs.items():
    print(name, "step s (median, excl. first):", round(sorted(times[1:])[len(times[1:]) // 2], 3),
          "losses step 0:", {k: round(v, 5) for k, v in losses[0].items()},
          "mean loss:", round(sum(l["loss"] for l in losses) / len(losses), 5))
f, b = runs["fp32"][2], runs["bf16"][2]
print("step-0 relative loss difference bf16 vs fp32:", {k: f"{abs(b[0][k] - f[0][k]) / abs(f[0][k]):.2e}" for k in f[0]})
print("per-step total loss fp32:", [round(l["loss"], 4) for l in f])
print("per-step total loss bf16:", [round(l["loss"], 4) for l in b])

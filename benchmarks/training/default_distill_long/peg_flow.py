"""Why the distilled candidate fails the peg insertion: the flow of the peg's pixels in the first view of an episode.

For each seed, the start and goal views of ``doduo eval manipulation --task peg`` are rendered and the shipped
network and a candidate predict the flow from start to goal, refined by DIS as the default ships and as the
network alone at the default's working size. Printed per model: the share of the peg's pixels whose match
lands on the peg in the goal view (the policy's candidates: none on the peg means no action) and the median
error against the exact flow. Usage:

    python benchmarks/training/default_distill_long/peg_flow.py runs/default_distill_long/model.safetensors [--seeds 10 16]
"""
from __future__ import annotations

import argparse

import numpy as np
import torch

import doduo
from doduo.manipulation.peg import PegTask
from doduo.loading import load_as_default
from doduo.pretrained import DEFAULT_NETWORK_SIZE, bundled_weights


def peg_flow(model, task: PegTask, seed: int) -> tuple[float, float]:
    """(share of peg pixels matched onto the goal's peg, median error in px) for episode ``seed``'s first view."""
    start, goal = task.episode(seed)
    now, then = task.observe(start), task.observe(goal)
    truth = task.oracle_flow(now, start, goal)  # [H, W, 2]
    flow = model.flow(now.rgb, then.rgb)[0].permute(1, 2, 0).numpy()  # [H, W, 2]
    h, w = now.mask.shape
    ys, xs = np.nonzero(now.mask)
    tx = np.clip(np.rint(xs + flow[ys, xs, 0]), 0, w - 1).astype(int)
    ty = np.clip(np.rint(ys + flow[ys, xs, 1]), 0, h - 1).astype(int)
    return float(then.mask[ty, tx].mean()), float(np.median(np.linalg.norm(flow[ys, xs] - truth[ys, xs], axis=1)))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("candidate", help="the candidate weights file")
    ap.add_argument("--seeds", type=int, nargs=2, default=(10, 16), metavar=("FIRST", "END"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    task = PegTask()
    models = {}
    for tag, path in (("shipped", str(bundled_weights())), ("candidate", args.candidate)):
        models[f"{tag} as shipped"] = load_as_default(path)
        models[f"{tag} network alone"] = doduo.load(path, **DEFAULT_NETWORK_SIZE)
    for seed in range(*args.seeds):
        parts = [f"{name}: on the peg {on:.2f}, median error {err:.1f} px"
                 for name, (on, err) in ((n, peg_flow(m, task, seed)) for n, m in models.items())]
        print(f"seed {seed}: " + " | ".join(parts), flush=True)


if __name__ == "__main__":
    main()

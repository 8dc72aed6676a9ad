"""Is int8 dynamic quantization worth it for the default's network on this CPU? The semantic prior's and the
transformer's linear layers quantized (``torch.ao.quantization.quantize_dynamic``, qint8 weights, int8
activations per batch) against float32: each part's time (alternated, best round), the share of semantic
candidate cells kept and the largest flow difference, at the tracker's working size (192x256, prior on the
1/16 grid) on a real frame pair. Usage: python benchmarks/performance/int8_check.py [--threads 2] [--rounds 5]
"""
from __future__ import annotations

import copy
import warnings
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.ao.quantization import quantize_dynamic

from alternated import best_alternated, check_arguments  # beside this script

import doduo
from doduo.io import normalize

VTEST = Path("/usr/share/doc/opencv-doc/examples/data/vtest.avi")


def frames(size: tuple[int, int], gap: int) -> torch.Tensor:
    """Frames 0 and ``gap`` of OpenCV's vtest.avi (a random pair where it is missing) as [2, 3, H, W] in [0, 1]."""
    cap = cv2.VideoCapture(str(VTEST))
    out = []
    for i in range(gap + 1):
        ok, f = cap.read()
        if not ok:
            break
        if i in (0, gap):
            out.append(cv2.resize(cv2.cvtColor(f, cv2.COLOR_BGR2RGB), size[::-1], interpolation=cv2.INTER_AREA))
    if len(out) < 2:
        return torch.rand(2, 3, *size, generator=torch.Generator().manual_seed(0))
    return torch.from_numpy(np.stack(out)).permute(0, 3, 1, 2).float() / 255.0


def main() -> None:
    args = check_arguments(__doc__)
    torch.set_num_threads(args.threads)
    net = doduo.load(bf16=False).net  # float32 throughout, the int8 copy beside it
    with warnings.catch_warnings():  # torch.ao's deprecation notice (torchao is the successor; not installed)
        warnings.simplefilter("ignore")
        q_net = copy.deepcopy(net)
        q_net.dino = quantize_dynamic(q_net.dino, {torch.nn.Linear}, dtype=torch.qint8)
        q_net.unimatch.transformer = quantize_dynamic(q_net.unimatch.transformer, {torch.nn.Linear}, dtype=torch.qint8)
    x = normalize(frames(tuple(args.size), 12))  # [2, 3, H, W]
    with torch.no_grad():
        outs = {}
        for name, n in (("float32", net), ("int8", q_net)):
            s = n.encode_image(x)
            outs[name] = n.match_states(s.take(0, 1), s.take(1, 2), upsample=True)
        ref, q = outs["float32"], outs["int8"]
        same = (ref.matching.index.sort(-1).values == q.matching.index.sort(-1).values).all(-1).float().mean()
        kept = np.mean([len(set(a.tolist()) & set(b.tolist())) / len(a)
                        for a, b in zip(ref.matching.index[0], q.matching.index[0])])
        diff = (ref.flow - q.flow).norm(dim=1)
        grid = (args.size[0] // 8, args.size[1] // 8)
        factor = net.prior_stride // 8
        from doduo.models.doduo_net import coarse_prior_tokens

        feats = net.unimatch.backbone(x)
        f0, f1 = (feats[-1] if isinstance(feats, (list, tuple)) else feats).chunk(2)
        parts = {"prior (2 images)": {n: (lambda m=m: coarse_prior_tokens(m.dino, x, grid, factor)) for n, m in (("float32", net), ("int8", q_net))},
                 "transformer (1 pair)": {n: (lambda m=m: m.unimatch.transformer(f0, f1)) for n, m in (("float32", net), ("int8", q_net))}}
        print(f"{args.size[1]}x{args.size[0]}, {args.threads} threads, best of {args.rounds} alternated rounds:")
        for part, fns in parts.items():
            best = best_alternated(fns, args.rounds)
            print(f"  {part}: float32 {best['float32']:.3f} s, int8 {best['int8']:.3f} s ({best['float32'] / best['int8']:.2f}x)")
    print(f"candidate sets: {100 * float(same):.1f} % of cells identical, {100 * kept:.1f} % of candidates kept; "
          f"flow difference median {float(diff.median()):.2f} px, max {float(diff.max()):.2f} px")


if __name__ == "__main__":
    main()

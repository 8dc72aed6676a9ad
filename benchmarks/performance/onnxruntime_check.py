"""Is ONNX Runtime worth it for the default's network on this CPU? The network (prior included) exported to
ONNX (:mod:`doduo.deploy`) and run by ONNX Runtime against eager PyTorch, alternated, best round kept, and
the largest flow difference, at the tracker's working size (192x256). The graph is the network as ``doduo
export`` writes it (the prior on the flow grid: the 1/16 grid's antialiased resize has no opset-17 ONNX
form), so both contenders run the same, slightly larger, computation as the default's network. onnxruntime
is not a dependency of doduo: install it where this script runs (``pip install onnxruntime``).
Usage: python benchmarks/performance/onnxruntime_check.py [--threads 2] [--rounds 5] [--size H W]
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import torch

from alternated import best_alternated, check_arguments  # beside this script

import doduo
from doduo.deploy import export_model
from doduo.io import normalize


def main() -> None:
    args = check_arguments(__doc__)
    import onnxruntime as ort

    torch.set_num_threads(args.threads)
    model = doduo.load(refine=None)  # the network as `doduo export` exports it
    h, w = args.size
    g = torch.Generator().manual_seed(0)
    src, dst = (normalize(torch.rand(1, 3, h, w, generator=g)) for _ in range(2))
    with tempfile.TemporaryDirectory() as tmp:
        path = export_model(model, (h, w), Path(tmp) / "flow.onnx")
        opts = ort.SessionOptions()
        opts.intra_op_num_threads, opts.inter_op_num_threads = args.threads, 1
        session = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    feeds = {"src": src.numpy(), "dst": dst.numpy()}
    net = model.net
    net.widen_ties = False  # as the export (ties are not widened in a static graph)

    def eager():
        with torch.no_grad():
            return net(src, dst).flow

    def onnx():
        return torch.from_numpy(session.run(["flow"], feeds)[0])

    diff = float((eager() - onnx()).abs().max())
    best = best_alternated({"eager": eager, "onnxruntime": onnx}, args.rounds)
    print(f"network pass (both images, prior included) at {w}x{h}, {args.threads} threads, onnxruntime {ort.__version__}, "
          f"best of {args.rounds} alternated rounds: eager {best['eager']:.3f} s, onnxruntime {best['onnxruntime']:.3f} s "
          f"({best['eager'] / best['onnxruntime']:.2f}x); max |flow difference| {diff:.2e} px")


if __name__ == "__main__":
    main()

"""`doduo export`: the flow network as an ONNX graph or a torch.export program."""
from __future__ import annotations

import argparse

from .common import positive_int


def _run(args: argparse.Namespace) -> int:
    import doduo
    from doduo.export import export_model

    model = doduo.load(args.model)
    fmt = "torch" if args.output.endswith(".pt2") else "onnx"
    print(export_model(model, tuple(args.size), args.output, fmt))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export the flow network (ONNX .onnx or torch.export .pt2) at a fixed size")
    p.add_argument("-o", "--output", required=True, help="output file: .onnx or .pt2")
    p.add_argument("--model", default=None, help="model name or checkpoint path (default: doduo)")
    p.add_argument("--size", type=positive_int, nargs=2, default=[256, 256], metavar=("H", "W"))
    p.set_defaults(func=_run)

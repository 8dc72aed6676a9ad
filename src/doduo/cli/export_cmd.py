"""`doduo export`: the flow network as an ONNX graph or a torch.export program."""
from __future__ import annotations

import argparse

from .common import add_model_options, load_model_from_args

DEFAULT_SIZE = (256, 256)  # the graph's (H, W) when --resolution is not given


def _run(args: argparse.Namespace) -> int:
    from doduo.deploy import export_model

    if args.bf16 not in (None, "off"):
        raise ValueError("the exported graph runs in float32 (bf16 is an autocast of the eager model); drop --bf16")
    if args.refine not in (None, "none"):
        raise ValueError("the exported graph is the network; the DIS refinement runs in OpenCV on its output; drop --refine")
    size = tuple(args.resolution or DEFAULT_SIZE)
    model = load_model_from_args(args, refine="none")
    fmt = "torch" if args.output.endswith(".pt2") else "onnx"
    print(export_model(model, size, args.output, fmt))
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("export", help="export the flow network (ONNX .onnx or torch.export .pt2) at a fixed size",
                       description="Export the flow network at the fixed size --resolution H W "
                                   f"(default {DEFAULT_SIZE[0]} {DEFAULT_SIZE[1]}).")
    p.add_argument("-o", "--output", required=True, help="output file: .onnx or .pt2")
    add_model_options(p)
    p.set_defaults(func=_run)

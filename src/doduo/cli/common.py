"""Options shared by the commands that run a correspondence model, and argparse value checks.

The ``type=`` functions below reject bad option values when the command line is parsed (exit
code 2, argparse's one-line usage error), before any model loads or any file is written.
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Iterable, Optional


def _int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    v = _int(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {v}")
    return v


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    v = _int(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {v}")
    return v


def port(text: str) -> int:
    """A TCP port, 0 (any free port) to 65535."""
    v = _int(text)
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"a port must be in 0..65535 (0 = any free port), got {v}")
    return v


def positive_float(text: str) -> float:
    """A finite float > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (v > 0 and v != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def device(text: str) -> str:
    """A torch device this build can use (``cpu`` is accepted without importing torch)."""
    if text == "cpu":
        return text
    from doduo.base import check_device

    try:
        check_device(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def add_model_options(p: argparse.ArgumentParser) -> None:
    """--model, --device, --resolution, --max-side, --max-pixels, --bf16, --threads."""
    p.add_argument("--model", default=None, help="model name (see `doduo models`) or checkpoint path; default: doduo")
    p.add_argument("--device", type=device, default="cpu", help="torch device, e.g. cpu or cuda")
    p.add_argument("--resolution", type=positive_int, nargs=2, metavar=("H", "W"),
                   help="working resolution (multiples of 16)")
    p.add_argument("--max-side", type=positive_int, default=None, help="downscale inputs whose longer side exceeds this")
    p.add_argument("--max-pixels", type=nonnegative_int, default=None,
                   help="pixel budget: downscale inputs whose working size exceeds this many pixels "
                        "(default 524288; 0 = no budget)")
    p.add_argument("--bf16", action="store_true", help="bfloat16 autocast for the semantic prior (faster, less exact)")
    p.add_argument("--threads", type=nonnegative_int, default=0, help="torch CPU threads (0 = torch default)")


def load_model(args: argparse.Namespace):
    """The model the options name, with the options applied."""
    import torch

    import doduo

    if args.threads:
        torch.set_num_threads(args.threads)
    opts = {}
    if args.resolution:
        opts["resolution"] = tuple(args.resolution)
    if args.max_side:
        opts["max_side"] = args.max_side
    if getattr(args, "max_pixels", None) is not None:
        opts["max_pixels"] = args.max_pixels or None
    if args.bf16:
        opts["bf16"] = True
    return doduo.load(args.model, device=args.device, **opts)


def check_outputs(outputs: Iterable[os.PathLike], inputs: Iterable[Optional[os.PathLike]]) -> None:
    """Raise a ValueError when an output path would overwrite one of the command's input files."""
    given = {Path(p).resolve() for p in inputs if p is not None and Path(p).exists()}
    for out in outputs:
        if Path(out).resolve() in given:
            raise ValueError(f"output {out} is one of the inputs; choose another -o so the input is not overwritten")


def check_output_folder(path: os.PathLike) -> None:
    """Raise a ValueError when ``path`` exists and is not a folder (it would be written into)."""
    if Path(path).exists() and not Path(path).is_dir():
        raise ValueError(f"-o {path} exists and is not a folder; give a folder path")

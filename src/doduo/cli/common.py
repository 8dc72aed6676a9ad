"""Options shared by the commands that run a correspondence model, and argparse value checks.

The ``type=`` functions below reject bad option values when the command line is parsed (exit
code 2, argparse's one-line usage error), before any model loads or any file is written.
"""
from __future__ import annotations

import argparse
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Iterable, Optional, Sequence

if TYPE_CHECKING:
    from doduo.interface import CorrespondenceModel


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


def _float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None


def unit_float(text: str) -> float:
    """A number in [0, 1] (a confidence, or a difference of confidences)."""
    v = _float(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return v


def positive_float(text: str) -> float:
    """A finite float > 0."""
    v = _float(text)
    if not (v > 0 and v != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return v


def device(text: str) -> str:
    """A torch device this build can use (``cpu`` is accepted without importing torch)."""
    if text == "cpu":
        return text
    from doduo.checks import check_device

    try:
        check_device(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def mode_seeking_arg(text: str) -> "tuple[int, int] | str":
    """``--mode-seeking``: ``"off"`` or ``"R,S"`` (radius and steps, integers >= 1) -> ``"off"`` or ``(R, S)``."""
    if text == "off":
        return text
    from ..models.mode_seeking import check_mode_seeking

    try:
        radius, steps = (int(v) for v in text.split(","))
        return check_mode_seeking((radius, steps))[:2]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected R,S (radius and steps, integers >= 1, e.g. 6,8) or off, got {text!r}") from None


BF16_CHOICES = ("off", "auto", "prior", "features", "all")  # --bf16 MODE (doduo.precision.BF16_MODES; off = False)
MODEL_HELP = "model name (see `doduo models`) or weights file; default: doduo"
DODUO_METHOD_HELP = ("the model the method 'doduo' of --methods stands for (a name or weights file); --resolution, "
                     "--bf16 and --max-pixels apply to it, --device to every method; default: doduo")


def add_model_options(p: argparse.ArgumentParser, model_help: str = MODEL_HELP) -> None:
    """The options of every command that loads a model: --model, --resolution H W, --bf16, --device, --max-pixels,
    --prior-stride, --refine.

    :func:`load_model_from_args` loads the model they name; :func:`model_options` gives the
    :func:`doduo.load` options they set (for commands that load several methods).
    """
    g = p.add_argument_group("model options")
    g.add_argument("--model", default=None, help=model_help)
    g.add_argument("--resolution", type=positive_int, nargs=2, metavar=("H", "W"),
                   help="fixed working resolution of the network (multiples of the model's stride); "
                        "default: from the input size")
    g.add_argument("--bf16", nargs="?", const="prior", choices=BF16_CHOICES, default=None, metavar="MODE",
                   help="bfloat16 autocast: prior (the semantic prior; --bf16 alone), features (the CNN encoder and "
                        "transformer), all, auto (features where the CPU/GPU has native bf16), off (float32 throughout); "
                        "default: the model's own (auto for doduo refined, off otherwise)")
    g.add_argument("--device", type=device, default="cpu", help="torch device, e.g. cpu or cuda; default cpu")
    g.add_argument("--max-pixels", type=nonnegative_int, default=None,
                   help="pixel budget: downscale inputs whose working size exceeds this many pixels "
                        "(default 524288; 0 = no budget)")
    g.add_argument("--prior-stride", type=int, choices=(8, 16), default=None,
                   help="input pixels per semantic-prior token of a Doduo network: 8 = one per flow cell (the paper's), "
                        "16 = a grid half as fine (4x fewer tokens); default: the model's own (16 for doduo refined, else 8)")
    from ..pretrained import DEFAULT_ROTATIONS  # the refined default's, named in the help

    n, gate, margin = (DEFAULT_ROTATIONS[k] for k in ("test_rotations", "rotation_gate", "rotation_margin"))
    g.add_argument("--test-rotations", type=positive_int, default=None, metavar="N",
                   help="also try the target turned by every 360/N degrees and keep the most confident answer "
                        "(4: every 90, 8: every 45; up to N times the cost); 1 = none; default: the model's own "
                        f"({n} for doduo refined, gated at {gate} with a margin of {margin}; 1 otherwise)")
    g.add_argument("--rotation-gate", type=unit_float, default=None, metavar="C",
                   help="with --test-rotations: try the turns only for images whose plain mean confidence is below C "
                        f"(the others cost one prediction); default: the model's own ({gate} for doduo refined, else always)")
    g.add_argument("--rotation-margin", type=unit_float, default=None, metavar="M",
                   help="with --test-rotations: a turned answer replaces the plain one only when its mean confidence "
                        f"is higher by more than M; default: the model's own ({margin} for doduo refined, else 0)")
    g.add_argument("--mode-seeking", type=mode_seeking_arg, default=None, metavar="R,S|off",
                   help="a Doduo network's flow moved by S mean-shift steps to the nearest peak of its cost volume, in "
                        "a window of radius R cells (e.g. 6,8); off = the paper's soft-argmax flow (the default)")
    g.add_argument("--refine", choices=("dis", "none"), default=None,
                   help="refine the flow with OpenCV DIS started from the model's flow (pixel precision); "
                        "none = the network's own flow; default: the model's own (dis for doduo, none otherwise)")


def model_options(args: argparse.Namespace) -> dict:
    """The :func:`doduo.load` options that the model options on the command line set (only those given)."""
    opts: dict = {}
    if args.resolution:
        opts["resolution"] = tuple(args.resolution)
    if args.max_pixels is not None:
        opts["max_pixels"] = args.max_pixels or None  # 0 = no budget
    if args.bf16 is not None:
        opts["bf16"] = False if args.bf16 == "off" else args.bf16
    if args.refine is not None:
        opts["refine"] = args.refine  # "none" = no refinement (doduo.refine.make_refiner)
    if getattr(args, "prior_stride", None) is not None:
        opts["prior_stride"] = args.prior_stride
    for key in ("test_rotations", "rotation_gate", "rotation_margin"):
        if getattr(args, key, None) is not None:
            opts[key] = getattr(args, key)
    if getattr(args, "mode_seeking", None) is not None:
        opts["mode_seeking"] = None if args.mode_seeking == "off" else args.mode_seeking
    return opts


def model_name(args: argparse.Namespace) -> str:
    """The name or file that ``--model`` gives, the default model when it is not given."""
    from doduo import DEFAULT_MODEL

    return args.model or DEFAULT_MODEL


def load_model_from_args(args: argparse.Namespace, device: Optional[str] = None, **extra) -> "CorrespondenceModel":
    """The model the model options name, loaded with them (``device`` overrides ``--device``; ``extra``:
    further :func:`doduo.load` options of the command, e.g. ``max_side``)."""
    import doduo

    opts = {**model_options(args), **{k: v for k, v in extra.items() if v is not None}}
    try:
        return doduo.load(model_name(args), device=device or args.device, **opts)
    except TypeError as exc:  # a model without a bf16 mode (the baselines) refuses the option
        if "bf16" in opts and "bf16" in str(exc):
            raise ValueError(f"model {model_name(args)!r} has no bf16 mode; drop --bf16") from None
        if "prior_stride" in opts and "prior_stride" in str(exc):
            raise ValueError(f"model {model_name(args)!r} is not a Doduo network; drop --prior-stride") from None
        if "mode_seeking" in opts and "mode_seeking" in str(exc):
            raise ValueError(f"model {model_name(args)!r} is not a Doduo network; drop --mode-seeking") from None
        raise


def method_options(args: argparse.Namespace, methods: Sequence[str]) -> tuple[list[str], dict[str, dict]]:
    """For a command comparing ``methods``: the list with ``doduo`` replaced by ``--model``, and the
    :func:`doduo.load` options of that entry (``{name: options}``).

    The model options describe the method ``doduo``; giving them without ``doduo`` among the methods
    is an error (they would change nothing).
    """
    from doduo import DEFAULT_MODEL

    given = args.model is not None or bool(model_options(args))
    if DEFAULT_MODEL not in methods:
        if given:
            raise ValueError(f"--model, --resolution, --bf16 and --max-pixels set the method '{DEFAULT_MODEL}'; "
                             f"add {DEFAULT_MODEL} to --methods or drop them")
        return list(methods), {}
    name, opts = model_name(args), model_options(args)
    if opts and name != DEFAULT_MODEL and name in methods:
        raise ValueError(f"--model {name} is also in --methods, and the model options would apply to both; "
                         "measure one of them in a separate run")
    return [name if m == DEFAULT_MODEL else m for m in methods], {name: opts}


def add_max_side_option(p: argparse.ArgumentParser) -> None:
    """--max-side: downscale inputs whose longer side exceeds it (a :func:`doduo.load` option)."""
    p.add_argument("--max-side", type=positive_int, default=None, help="downscale inputs whose longer side exceeds this")


def add_threads_option(p: argparse.ArgumentParser) -> None:
    """--threads: torch CPU threads."""
    p.add_argument("--threads", type=nonnegative_int, default=0, help="torch CPU threads (0 = torch default)")


def apply_threads(args: argparse.Namespace) -> None:
    """Set torch's CPU thread count when ``--threads`` asks for one."""
    if args.threads:
        import torch

        torch.set_num_threads(args.threads)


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


def add_report_options(p: argparse.ArgumentParser, json_help: str = "write the report (settings, results, record) "
                       "to this JSON file", json_required: bool = False, table: bool = True, merge: bool = True) -> None:
    """The options every benchmark of the group spells the same way: --json, --markdown, --merge OLD.json, --quiet, --threads.

    ``table=False`` leaves out --markdown, ``merge=False`` leaves out --merge (``doduo eval tapvid``: one model, resumable).
    """
    p.add_argument("--json", required=json_required, default=None, help=json_help)
    if table:
        p.add_argument("--markdown", default=None, help="write the table as Markdown to this file")
    if merge:
        p.add_argument("--merge", metavar="OLD.json", default=None,
                       help="add or replace this run's methods in an earlier --json report made with the same settings "
                            "(e.g. re-measure one model alone); the table then shows all methods")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    add_threads_option(p)


def read_merge(path: Optional[str]) -> Optional[dict]:
    """The earlier report that ``--merge`` names (None without --merge)."""
    if path is None:
        return None
    if not Path(path).is_file():
        raise FileNotFoundError(f"--merge {path}: no such report; give an earlier --json file or drop --merge")
    return json.loads(Path(path).read_text())

"""Command-line interface: ``doduo <command> ...`` (also ``python -m doduo``).

Each command lives in its own module of this package exposing ``register(subparsers)``, which adds
a sub-parser whose ``func`` attribute takes the parsed arguments (``eval_articulation_cmd`` and
``eval_manipulation_cmd`` add theirs to the ``eval`` group). The CLI is a thin layer over the
library: no computation lives here.
"""
from __future__ import annotations

import argparse
import importlib
import os
import re
import sys
import warnings
from typing import NoReturn, Optional, Sequence

# module name (in doduo.cli) for each command group, in help order
COMMAND_MODULES = (
    "match_cmd",
    "models_cmd",
    "export_cmd",
    "train_cmd",
    "eval_cmd",
    "track_cmd",
    "articulation_cmd",
    "view_cmd",
)
SUBCOMMAND_DESTS = ("train_command", "eval_command", "articulation_command")  # nested commands, for error lines


class _Parser(argparse.ArgumentParser):
    """argparse's parser with a pointer to the command groups when a command name is not known."""

    def error(self, message: str) -> NoReturn:
        commands = [a.metavar or a.dest for a in self._actions if isinstance(a, argparse._SubParsersAction)]
        m = re.match(r"argument ([^:]+): invalid choice: '([^']*)'", message)
        m = m if m and m.group(1) in commands else None  # an unknown command, not a bad option value
        if m and m.group(2).endswith((".yaml", ".yml")):
            message += "; a config goes after run: doduo train run CONFIG"
        elif m:
            message += "; training commands are under `doduo train`, every benchmark under `doduo eval` (see doduo --help)"
        super().error(message)


def build_parser() -> argparse.ArgumentParser:
    """The full argument parser with every available command."""
    parser = _Parser(prog="doduo", description="Dense visual correspondence (Doduo).")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(f"doduo.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"doduo.cli.{name}":
                continue  # command not part of this build
            raise
        module.register(sub)
    return parser


def _one_line(exc: BaseException) -> str:
    """The first non-empty line of an exception's message (its type name when it has none)."""
    msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
    lines = [line.strip() for line in str(msg).splitlines() if line.strip()]
    return lines[0] if lines else type(exc).__name__


def _errors() -> tuple[type[BaseException], ...]:
    """Exceptions that are reported as one line (exit 1): bad input, files, resources, arithmetic."""
    import pickle

    import yaml

    return (ValueError, KeyError, OSError, RuntimeError, ArithmeticError, EOFError, pickle.UnpicklingError,
            yaml.YAMLError, MemoryError)


def main(argv: Optional[Sequence[str]] = None) -> int:
    """Entry point of the ``doduo`` command.

    Usage errors exit with 2 (argparse), every other failure prints one line ``doduo CMD: error:
    ...`` and exits with 1; warnings (e.g. the pixel-budget notice) print as one ``notice`` line.
    """
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and isinstance(getattr(args, "overrides", None), list) and all("=" in a and not a.startswith("-") for a in extra):
        args.overrides += extra  # key=value after an option (`train run CFG --resume threads=2`): argparse leaves them over
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    name = " ".join(str(getattr(args, k)) for k in ("command", *SUBCOMMAND_DESTS) if getattr(args, k, None))

    def notice(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ARG001
        print(f"doduo {name}: notice: {_one_line(Warning(message))}", file=sys.stderr, flush=True)

    try:
        with warnings.catch_warnings():
            warnings.showwarning = notice
            code = int(args.func(args) or 0)
            sys.stdout.flush()  # a closed pipe (`doduo models | head`) surfaces here, not at exit
        return code
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())  # the reader left: stop quietly (Python's documented recipe)
        return 1
    except _errors() as exc:
        print(f"doduo {name}: error: {_one_line(exc)}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())

"""`doduo match SRC DST -o OUTDIR` and `doduo download NAME`."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .common import (add_max_side_option, add_model_options, add_threads_option, apply_threads, check_output_folder,
                     check_outputs, load_model_from_args, positive_int)


def _run_match(args: argparse.Namespace) -> int:
    from doduo.io import to_pair
    from doduo.pair_outputs import PAIR_FILES, write_pair_outputs

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    check_output_folder(args.output)
    check_outputs([Path(args.output) / n for n in PAIR_FILES], [args.src, args.dst])
    src, dst = to_pair(args.src, args.dst)  # bad input fails here, before the model loads or -o is made
    log(f"loading {args.model or 'the default model'} ...")
    apply_threads(args)
    model = load_model_from_args(args, max_side=args.max_side)
    summary = write_pair_outputs(model, src, dst, args.output, n_points=args.points, log=log)
    log(f"wrote {len(summary['files'])} files to {args.output}")
    print(json.dumps(summary, indent=2))
    return 0


def _run_download(args: argparse.Namespace) -> int:
    from doduo.hub import downloadable

    print(downloadable()[args.name].download())
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("match", help="dense correspondence for one image pair")
    p.add_argument("src", help="source image file")
    p.add_argument("dst", help="target image file")
    p.add_argument("-o", "--output", required=True, help="output folder")
    add_model_options(p)
    add_max_side_option(p)
    add_threads_option(p)
    p.add_argument("--points", type=positive_int, default=60, help="about how many correspondences matches.png draws (an n x n grid, n = round(sqrt(N)))")
    p.add_argument("--quiet", action="store_true", help="no status messages on stderr (the summary still prints)")
    p.set_defaults(func=_run_match)
    d = sub.add_parser("download", help="fetch weights from their online source (needs network)")
    from doduo.hub import downloadable

    d.add_argument("name", choices=list(downloadable()))
    d.set_defaults(func=_run_download)

"""``doduo eval articulation``: joint estimation on rendered MuJoCo scenes with ground truth, paper-style tables."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from .articulation_cmd import add_joint_options, joint_threshold
from .common import DODUO_METHOD_HELP, add_model_options, add_report_options, apply_threads, method_options, positive_int, read_merge

DEFAULT_METHODS = ("oracle", "doduo", "dinov2-softargmax", "dis")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``articulation`` to the ``eval`` group."""
    b = sub.add_parser("articulation", help="joint estimation on rendered MuJoCo scenes with ground truth; "
                       "prints the paper-style table")
    b.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS),
                   help="registry names, weights files or 'oracle' (true flow); unloadable models are skipped; "
                        f"default {' '.join(DEFAULT_METHODS)}")
    b.add_argument("--n", type=positive_int, default=30, help="number of pairs (cycling cabinet, laptop, drawer)")
    b.add_argument("--size", type=positive_int, default=256, help="image side in pixels")
    b.add_argument("--auto-mask", action="store_true", help="discover the moving part instead of the true mask")
    add_report_options(b, json_help="write summaries, per-sample rows and the record to this JSON file")
    b.add_argument("--progress", action="store_true", help=argparse.SUPPRESS)  # the old spelling: progress is the default now
    add_joint_options(b, "known")
    add_model_options(b, model_help=DODUO_METHOD_HELP)
    b.set_defaults(func=_run)


def _run(args: argparse.Namespace) -> int:
    from doduo.articulation.benchmark import format_tables, run_benchmark
    from doduo.articulation.report import header, make_report, merge_reports

    joint_threshold(args)
    apply_threads(args)
    methods, options = method_options(args, args.methods)
    old = read_merge(args.merge)
    if old is not None:
        merge_reports(old, make_report({}, {}, vars(args)))  # other settings fail here, before the run
    summaries, rows = run_benchmark(methods, n=args.n, seed=args.seed, size=args.size, device=args.device,
                                    progress=not args.quiet, options=options, joint=args.joint, stride=args.stride,
                                    threshold=args.threshold, auto_mask=args.auto_mask)
    for name, s in summaries.items():
        if "skipped" in s:
            print(f"skipped {name}: {s['skipped']}")
    report = make_report(summaries, rows, vars(args), {k: v for k, v in vars(args).items() if k != "func"})
    if old is not None:
        report = merge_reports(old, report)
    table = format_tables(report["summaries"], header=header(report))
    print(table)
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2, default=float))
    if args.markdown:
        Path(args.markdown).write_text(table + "\n")
    return 0

"""``doduo eval manipulation``: the simulated goal-conditioned manipulation benchmark (thin wrapper)."""
from __future__ import annotations

import argparse
import json
from pathlib import Path

from .common import DODUO_METHOD_HELP, add_model_options, add_report_options, apply_threads, method_options, positive_int, read_merge

DEFAULT_METHODS = ("doduo", "dinov2-softargmax", "dis")


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``manipulation`` to the ``eval`` group."""
    b = sub.add_parser("manipulation", help="MuJoCo benchmark: cloth, plush and peg insertion; prints successes per task")
    b.add_argument("--task", default="all", help="cloth, plush, peg, a comma list, or all (default)")
    b.add_argument("--episodes", type=positive_int, default=10, help="episodes per task (default 10)")
    b.add_argument("--methods", nargs="+", default=list(DEFAULT_METHODS),
                   help="registry names, weights files or 'oracle' (exact simulator flow); "
                        f"default {' '.join(DEFAULT_METHODS)}")
    b.add_argument("--max-iters", type=positive_int, default=5, help="pick-and-place budget per episode (default 5)")
    b.add_argument("--size", type=positive_int, default=256, help="square image size of the camera (default 256)")
    b.add_argument("--seed", type=int, default=0, help="first episode seed (default 0)")
    b.add_argument("--rule", default="largest", choices=("largest", "median", "random"), help="point-selection rule")
    b.add_argument("--quantile", type=float, default=0.9, help="displacement quantile for --rule largest (default 0.9)")
    add_report_options(b, json_help="write the full report (settings, per-episode logs, record) here")
    b.add_argument("--gif-dir", default=None, help="write one rollout GIF and one H.264 MP4 per episode into this folder")
    add_model_options(b, model_help=DODUO_METHOD_HELP)
    b.set_defaults(func=_bench)


def _split(text: str) -> list[str]:
    return [t.strip() for t in text.split(",") if t.strip()]


def _bench(args: argparse.Namespace) -> int:
    from ..manipulation import PolicyConfig, SelectionConfig
    from ..manipulation.bench import TASKS, format_table, merge_reports, run_benchmark

    tasks = list(TASKS) if args.task == "all" else _split(args.task)
    for t in tasks:
        if t not in TASKS:
            raise ValueError(f"unknown task {t!r}; choose from {', '.join(TASKS)} or all")
    if args.episodes < 1 or args.max_iters < 1:
        raise ValueError("--episodes and --max-iters must be at least 1")
    apply_threads(args)
    methods, options = method_options(args, args.methods)
    config = PolicyConfig(selection=SelectionConfig(rule=args.rule, quantile=args.quantile))
    old = read_merge(args.merge)

    def progress(r) -> None:
        if not args.quiet:
            err = ", ".join(f"{k} {v * 100:.2f} cm" for k, v in r.final.items())
            print(f"{r.model:>20s} {r.task:>6s} ep {r.seed:3d}: {'success' if r.success else 'failure'} after "
                  f"{r.iterations} actions ({err}; {r.seconds:.1f} s)", flush=True)

    report = run_benchmark(methods, tasks, episodes=args.episodes, max_iters=args.max_iters, seed=args.seed,
                           size=args.size, config=config, gif_dir=Path(args.gif_dir) if args.gif_dir else None,
                           device=args.device, options=options, progress=progress)
    if old is not None:
        report = merge_reports(old, report)
    print(f"engine: {report['settings']['engine']}")
    table = format_table(report)
    print(table)
    for path, text in ((args.json, json.dumps(report, indent=1)), (args.markdown, table + "\n")):
        if path:
            Path(path).parent.mkdir(parents=True, exist_ok=True)
            Path(path).write_text(text)
            print(f"wrote {path}")
    return 0

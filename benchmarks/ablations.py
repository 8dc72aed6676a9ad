"""Table 2 ablations on this project's data at one reduced budget (issue 12, item 6).

Every row trains with ``doduo train run`` for the same number of steps, from the same weights, with the
same seed, data and crop size, and is then scored with ``doduo eval flow``
(:func:`doduo.eval.benchmarks.run_benchmarks`: ViSP Castle-simu, Middlebury Motorcycle, the stress set).

Rows (each one switch away from ``paper``; see docs/training.md "Losses and the Table 2 switches"):

* ``paper``: the paper's recipe, ``configs/default.yaml``;
* the seven Table 2 switches, ``configs/ablations/<row>.yaml`` (``base: ../default.yaml``);
* ``synthetic``: ``paper`` + supervised synthetic motion (``synthetic.ratio=0.8`` on the Debian wallpapers,
  as in ``configs/default_mixed.yaml``; beyond the paper);
* ``init``: the ``--init`` weights, evaluated without training (reference; only when ``--init`` is a file).

Every training row gets the same data overrides (:data:`COMMON`): a fresh random crop each time
(``data.crops_per_frame=0``, no feature cache, bf16 prior), every frame (``data.frame_stride=1``), one thread.

Resumable: a row whose ``model.safetensors`` exists is not retrained; one with ``last.pt`` continues
(``--resume``); a row's scores are kept in ``<run>/bench_{quick,full}.json``. ``results.json`` (atomic)
and ``table.md`` are rewritten after every row. A run folder made with another configuration (other
steps, init, ...) is refused, never mixed in. SIGTERM / Ctrl-C: the trainers checkpoint and stop. A row's
folder is locked (``flock`` on ``<run>/.ablations.lock``, inherited by its trainer) so two runners, or a
runner and the orphaned trainer of a killed one, never train the same row at once.

Run (the full table; ``--parallel 2`` on a machine with 2 free cores):
    OMP_NUM_THREADS=1 nice -n 19 .venv/bin/python benchmarks/ablations.py --steps 300
Smoke check:
    OMP_NUM_THREADS=1 nice -n 19 .venv/bin/python benchmarks/ablations.py --steps 2 --quick \\
        --rows paper synthetic --runs runs/ablations_scratch --out /tmp/abl
"""
from __future__ import annotations
from __future__ import annotations

import argparse
import shlex
import signal
import sys
from pathlib import Path
from typing import Optional

sys.path.insert(0, str(Path(__file__).resolve().with_suffix("")))  # benchmarks/ablations/: the rows, runner and table
from ablation_rows import (COMMON, DEFAULT_INIT, ROOT, ROW_BY_NAME, ROW_NAMES, ROWS, Row, Settings,  # noqa: E402,F401
                           abs_path, config_diff, eval_command, rel_path, resolve, train_command, train_overrides)
from ablation_runner import LOCK_NAME, Runner  # noqa: E402,F401
from ablation_table import COLUMNS, markdown  # noqa: E402,F401


def parse_args(argv: Optional[list[str]] = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--rows", nargs="+", default=list(ROW_NAMES), choices=ROW_NAMES, metavar="ROW",
                   help=f"rows to run (default: all): {', '.join(ROW_NAMES)}")
    p.add_argument("--steps", type=int, default=300, help="optimizer steps of every row (default 300)")
    p.add_argument("--seed", type=int, default=12345)
    p.add_argument("--init", default=DEFAULT_INIT, help=f"start weights of every row, or 'none' (default {DEFAULT_INIT})")
    p.add_argument("--quick", action="store_true", help="the small benchmark settings (not comparable with full)")
    p.add_argument("--parallel", type=int, default=1, help="rows at once (each one process, one thread)")
    p.add_argument("--threads", type=int, default=1, help="OMP threads of each evaluation process (training: threads=1)")
    p.add_argument("--device", default="cpu", help="training and evaluation device (default cpu)")
    p.add_argument("--checkpoint-every", type=int, default=25, help="steps between checkpoints (resume granularity)")
    p.add_argument("--set", dest="extra", nargs="+", default=[], metavar="KEY=VALUE",
                   help="extra overrides for every training row (e.g. loss.legacy_warp=false)")
    p.add_argument("--runs", default="runs/ablations", help="run folders root (default runs/ablations)")
    p.add_argument("--out", default="benchmarks/ablations", help="results.json + table.md folder")
    args = p.parse_args(argv)
    if args.init.lower() in ("none", "null", "scratch", ""):
        args.init = None
    if args.steps < 1:
        p.error("--steps must be >= 1")
    return args


def main(argv: Optional[list[str]] = None) -> int:
    args = parse_args(argv)
    if args.init and not abs_path(args.init).is_file():
        raise SystemExit(f"--init {args.init} not found")
    s = Settings(steps=args.steps, seed=args.seed, init=args.init, runs=args.runs, device=args.device,
                 checkpoint_every=args.checkpoint_every, extra=list(args.extra))
    rows = [ROW_BY_NAME[n] for n in ROW_NAMES if n in args.rows and not (n == "init" and not s.init)]
    for r in rows:  # fail fast on a bad override, before anything runs
        if r.config is not None:
            resolve(r, s)
    command = shlex.join([rel_path(sys.executable), rel_path(sys.argv[0]), *sys.argv[1:]])
    runner = Runner(s, args.quick, abs_path(args.out), args.threads, command)
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, runner.terminate)
    failed = runner.run(rows, args.parallel)
    runner.save()
    print(f"[ablations] wrote {runner.out / 'results.json'} and {runner.out / 'table.md'}"
          + (f"; {failed} row(s) not finished" if failed else ""), flush=True)
    if runner.stop.is_set():
        return 143
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())

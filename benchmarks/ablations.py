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

import argparse
import csv
import fcntl
import json
import os
import shlex
import signal
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from statistics import median
from typing import Optional

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_INIT = "runs/default_stage2/model.safetensors"
LOCK_NAME = ".ablations.lock"
SYNTHETIC_PHOTOS = ["/usr/share/backgrounds", "/usr/share/wallpapers"]

# Data / precision overrides shared by every training row (the same stream of fresh crops for all).
COMMON = ["data.crops_per_frame=0", "data.cache_dir=null", "model.prior_bf16=true", "data.frame_stride=1",
          "threads=1", "progress=false", "snapshot_every=0"]


@dataclass(frozen=True)
class Row:
    """One line of the table: a config file plus the overrides of its switch."""

    name: str
    label: str  # Table 2 wording
    config: Optional[str]  # relative to the repository; None = evaluation only (the init weights)
    switch: tuple[str, ...] = ()  # the overrides that make this row (beyond its config file)
    paper: bool = True  # a row of the paper's Table 2 (False: beyond the paper / reference)


ROWS: tuple[Row, ...] = (
    Row("paper", "full model (paper recipe)", "configs/default.yaml"),
    Row("no_visible_mask", "w/o visible-region mask", "configs/ablations/no_visible_mask.yaml"),
    Row("cycle_mask", "w cycle-consistency mask", "configs/ablations/cycle_mask.yaml"),
    Row("no_featuremetric", "w/o feature-metric loss", "configs/ablations/no_featuremetric.yaml"),
    Row("no_photometric", "w/o photometric loss", "configs/ablations/no_photometric.yaml"),
    Row("no_regularizer", "w/o flow regularizer", "configs/ablations/no_regularizer.yaml"),
    Row("smoothness", "w smoothness regularizer", "configs/ablations/smoothness.yaml"),
    Row("no_semantic_prior", "w/o semantic prior (dense)", "configs/ablations/no_semantic_prior.yaml"),
    Row("synthetic", "+ synthetic motion, ratio 0.8 (beyond the paper)", "configs/default.yaml",
        ("synthetic.ratio=0.8", "synthetic.photo_dirs=[" + ",".join(SYNTHETIC_PHOTOS) + "]"), paper=False),
    Row("init", "init weights, no training (reference)", None, paper=False),
)
ROW_NAMES = tuple(r.name for r in ROWS)
ROW_BY_NAME = {r.name: r for r in ROWS}

# (column, benchmark, sub-key, metric, scale, unit, higher is better)
COLUMNS = (
    ("Castle δ_avg", "castle", None, "delta_avg", 100.0, "%", True),
    ("Castle AD", "castle", None, "ad", 1.0, "px", False),
    ("Motorcycle EPE", "motorcycle", None, "epe", 1.0, "px", False),
    ("stress homography δ_avg", "stress", "homography", "delta_avg", 100.0, "%", True),
    ("stress non-rigid δ_avg", "stress", "nonrigid", "delta_avg", 100.0, "%", True),
)


@dataclass
class Settings:
    """What every row shares."""

    steps: int = 300
    seed: int = 12345
    init: Optional[str] = DEFAULT_INIT
    runs: str = "runs/ablations"
    device: str = "cpu"
    checkpoint_every: int = 25
    extra: list[str] = field(default_factory=list)  # --set KEY=VALUE, applied to every training row

    def row_dir(self, row: Row) -> Path:
        return _abs(self.runs) / row.name


def _abs(p: str | os.PathLike) -> Path:
    p = Path(p)
    return p if p.is_absolute() else ROOT / p


def _rel(p: str | os.PathLike) -> str:
    """``p`` relative to the repository root when it lies inside it (commands run there)."""
    p = Path(os.path.abspath(p))
    try:
        return str(p.relative_to(ROOT))
    except ValueError:
        return str(p)


def train_overrides(row: Row, s: Settings) -> list[str]:
    """Every ``key=value`` override of a training row, in order: shared data, budget, switch, --set."""
    if row.config is None:
        raise ValueError(f"row {row.name!r} is not trained")
    return [*COMMON, f"optim.steps={s.steps}", f"seed={s.seed}", f"model.init={s.init or 'none'}",
            f"device={s.device}", f"checkpoint_every={s.checkpoint_every}", f"out_dir={_rel(s.row_dir(row))}",
            *row.switch, *s.extra]


def resolve(row: Row, s: Settings):
    """The row's resolved :class:`doduo.train.TrainConfig` (what ``doduo train run`` will run)."""
    from doduo.train import load_config

    return load_config(ROOT / row.config, train_overrides(row, s))


def config_diff(a: dict, b: dict, prefix: str = "") -> dict[str, tuple]:
    """``{dotted key: (a value, b value)}`` of every leaf that differs between two nested dicts."""
    out = {}
    for k in sorted(set(a) | set(b)):
        va, vb = a.get(k), b.get(k)
        if isinstance(va, dict) and isinstance(vb, dict):
            out.update(config_diff(va, vb, f"{prefix}{k}."))
        elif va != vb:
            out[prefix + k] = (va, vb)
    return out


def _doduo() -> list[str]:
    """The ``doduo`` command of this interpreter's environment (relative to the repository when inside)."""
    exe = Path(sys.executable).with_name("doduo")
    return [_rel(exe)] if exe.is_file() else [_rel(sys.executable), "-m", "doduo"]


def train_command(row: Row, s: Settings, resume: bool = False) -> list[str]:
    cmd = [*_doduo(), "train", "run", row.config, *train_overrides(row, s)]
    return cmd + (["--resume"] if resume else [])


def eval_command(weights: Path, out: Path, quick: bool, device: str) -> list[str]:
    return [*_doduo(), "eval", "flow", "--methods", str(weights), "--json", str(out), "--device", device, "--quiet",
            *(["--quick"] if quick else [])]


# ----------------------------------------------------------------------------------------------- running
class Runner:
    """Trains / evaluates rows (optionally several at once), collecting results as rows finish."""

    def __init__(self, s: Settings, quick: bool, out: Path, threads: int, command: str):
        self.s, self.quick, self.out, self.command = s, quick, out, command
        self.env = {**os.environ, "OMP_NUM_THREADS": str(threads), "MKL_NUM_THREADS": str(threads),
                    "PYTHONUNBUFFERED": "1"}
        self.lock = threading.Lock()
        self.children: set[subprocess.Popen] = set()
        self.stop = threading.Event()
        self.results = self._load_results()

    # -------------------------------------------------------------- results file
    def _expected(self, row: Row) -> dict:
        """What identifies a row's result: its resolved config (or the init weights) and the benchmark mode."""
        from doduo.train.config import to_dict

        if row.config is None:
            return {"init": self.s.init, "quick": self.quick}
        return {"config": _normalize(to_dict(resolve(row, self.s))), "quick": self.quick}

    def _load_results(self) -> dict:
        path = self.out / "results.json"
        old = json.loads(path.read_text()) if path.is_file() else {}
        kept = {}
        for name, entry in old.get("rows", {}).items():
            row = ROW_BY_NAME.get(name)
            if row is None or (row.config is None and not self.s.init):
                continue
            if entry.get("identity") == self._expected(row):
                kept[name] = entry
            else:
                print(f"[ablations] dropping stale result of row {name!r} from {path} (other settings)", flush=True)
        return {"rows": kept}

    def save(self) -> None:
        from doduo.eval.resume import write_json_atomic

        with self.lock:
            rows = {n: self.results["rows"][n] for n in ROW_NAMES if n in self.results["rows"]}
            doc = {"command": self.command, "settings": self._settings_doc(), "rows": rows}
            write_json_atomic(self.out / "results.json", doc)
            tmp = self.out / ".table.md.tmp"
            tmp.write_text(markdown(doc))
            os.replace(tmp, self.out / "table.md")

    def _settings_doc(self) -> dict:
        s = self.s
        return {"steps": s.steps, "seed": s.seed, "init": s.init, "runs": s.runs, "device": s.device,
                "quick": self.quick, "common_overrides": COMMON, "extra_overrides": s.extra,
                "checkpoint_every": s.checkpoint_every}

    # -------------------------------------------------------------- processes
    def _call(self, cmd: list[str], log: Path, lock: int) -> int:
        """Run ``cmd`` with its output appended to ``log``; returns the exit status. The child inherits the
        row's lock, so the row stays locked while it runs even if this runner is killed."""
        if self.stop.is_set():
            return -signal.SIGTERM
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "a") as fh:
            fh.write(f"\n$ {shlex.join(cmd)}\n")
            fh.flush()
            proc = subprocess.Popen(cmd, cwd=ROOT, env=self.env, stdout=fh, stderr=subprocess.STDOUT, pass_fds=(lock,))
            with self.lock:
                self.children.add(proc)
            try:
                return proc.wait()
            finally:
                with self.lock:
                    self.children.discard(proc)

    def terminate(self, signum, frame) -> None:  # noqa: ARG002 - signal handler
        """Stop: ask every trainer to checkpoint and exit (SIGTERM), launch nothing new."""
        if not self.stop.is_set():
            print(f"[ablations] signal {signum}: checkpointing running rows and stopping", flush=True)
        self.stop.set()
        with self.lock:
            for p in self.children:
                if p.poll() is None:
                    p.send_signal(signal.SIGTERM)

    # -------------------------------------------------------------- one row
    def run_row(self, row: Row) -> dict:
        """Train (unless done) and evaluate one row; returns its entry (also stored in ``self.results``).

        Raises:
            RuntimeError: the row's folder is locked by another runner (or its orphaned trainer), holds a
                run of another configuration, or training / evaluation failed or was interrupted.
        """
        run = self.s.row_dir(row)
        run.mkdir(parents=True, exist_ok=True)
        lock = os.open(run / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise RuntimeError(f"{run} is in use by another process (lock {run / LOCK_NAME})") from None
            return self._run_row(row, run, lock)
        finally:
            os.close(lock)

    def _run_row(self, row: Row, run: Path, lock: int) -> dict:
        from doduo.train.config import to_dict

        entry: dict = {"label": row.label, "paper_row": row.paper, "identity": self._expected(row),
                       "runner_command": self.results["rows"].get(row.name, {}).get("runner_command", self.command)}
        if row.config is None:
            weights = _abs(self.s.init)
            entry.update(trained_steps=0, train_seconds=0.0, train_command=None)
        else:
            cfg = resolve(row, self.s)
            weights = run / "model.safetensors"
            stored = run / "config.yaml"
            if stored.is_file():
                from doduo.train import load_config

                diff = config_diff(_normalize(to_dict(load_config(stored))), _normalize(to_dict(cfg)))
                if diff:
                    raise RuntimeError(f"{run} was trained with another configuration ({_fmt_diff(diff)}); delete it "
                                       f"or choose another --runs folder")
            timing = _read_json(run / "ablation_timing.json") or {"sessions": []}
            if not weights.is_file():
                resume = (run / "last.pt").is_file()
                cmd = train_command(row, self.s, resume)
                print(f"[ablations] {row.name}: {'resume' if resume else 'train'} ({self.s.steps} steps)", flush=True)
                start = time.perf_counter()
                rc = self._call(cmd, run / "train.log", lock)
                timing["sessions"].append({"seconds": round(time.perf_counter() - start, 1), "resumed": resume,
                                           "rc": rc, "last_logged_step": _last_step(run)})
                _write_json(run / "ablation_timing.json", timing)
                if rc != 0 or not weights.is_file():
                    why = "interrupted" if self.stop.is_set() or rc == 0 else f"exit status {rc}"
                    raise RuntimeError(f"training {why}; see {run / 'train.log'}")
            entry.update(trained_steps=cfg.optim.steps,
                         train_seconds=round(sum(t["seconds"] for t in timing["sessions"]), 1),
                         train_sessions=len(timing["sessions"]), median_step_seconds=_median_step_time(run),
                         train_command=shlex.join(train_command(row, self.s)),
                         switch=_fmt_diff(config_diff(_normalize(to_dict(resolve(ROW_BY_NAME["paper"], self.s))),
                                                      _normalize(to_dict(cfg))), skip=("out_dir",)) or "—")
        bench = run / f"bench_{'quick' if self.quick else 'full'}.json"
        if not (bench.is_file() and bench.stat().st_mtime >= weights.stat().st_mtime):
            print(f"[ablations] {row.name}: benchmarks ({'quick' if self.quick else 'full'})", flush=True)
            start = time.perf_counter()
            rc = self._call(eval_command(weights, bench, self.quick, self.s.device), run / "eval.log", lock)
            wall = round(time.perf_counter() - start, 1)
            if rc != 0 or not bench.is_file():
                raise RuntimeError(f"benchmarks failed (exit status {rc}); see {run / 'eval.log'}")
            doc = json.loads(bench.read_text())
            doc["wall_seconds"] = wall
            _write_json(bench, doc)
        doc = json.loads(bench.read_text())
        (res,) = doc["models"].values()
        entry.update(weights=str(weights), eval_command=shlex.join(eval_command(weights, bench, self.quick, self.s.device)),
                     eval_seconds=res.get("seconds"), eval_wall_seconds=doc.get("wall_seconds"),
                     benchmark_settings={k: v for k, v in doc["settings"].items()}, scores=res,
                     metrics={col[0]: _metric(res, col) for col in COLUMNS})
        with self.lock:
            self.results["rows"][row.name] = entry
        self.save()
        return entry

    def run(self, rows: list[Row], parallel: int) -> int:
        """Every row; returns the number of rows that failed or were interrupted."""
        failed = 0
        self.save()
        with ThreadPoolExecutor(max_workers=max(1, parallel)) as pool:
            futures = {pool.submit(self._guarded, r): r for r in rows}
            for fut in as_completed(futures):
                row, err = futures[fut], fut.result()
                if err:
                    failed += 1
                    print(f"[ablations] {row.name}: {err}", flush=True)
                else:
                    m = self.results["rows"][row.name]["metrics"]
                    print(f"[ablations] {row.name}: done " + ", ".join(f"{k} {_fmt(v)}" for k, v in m.items()), flush=True)
        return failed

    def _guarded(self, row: Row) -> Optional[str]:
        if self.stop.is_set():
            return "not started (stopped)"
        try:
            self.run_row(row)
            return None
        except Exception as e:  # noqa: BLE001 - one failed row must not stop the others
            return f"{type(e).__name__}: {e}"


# ----------------------------------------------------------------------------------------------- helpers
def _normalize(d):
    return json.loads(json.dumps(d))


def _fmt_diff(diff: dict, skip: tuple = ()) -> str:
    return ", ".join(f"{k}={json.dumps(b)}" for k, (a, b) in diff.items() if k not in skip)


def _read_json(path: Path) -> Optional[dict]:
    return json.loads(path.read_text()) if path.is_file() else None


def _write_json(path: Path, obj) -> None:
    from doduo.eval.resume import write_json_atomic

    write_json_atomic(path, obj)


def _metric_rows(run: Path) -> list[dict]:
    path = run / "metrics.csv"
    if not path.is_file():
        return []
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def _last_step(run: Path) -> Optional[int]:
    rows = _metric_rows(run)
    return int(float(rows[-1]["step"])) if rows else None


def _median_step_time(run: Path) -> Optional[float]:
    """Median seconds per optimizer step over the logged intervals (no start-up, no benchmarks)."""
    vals = [float(r["step_time"]) for r in _metric_rows(run) if r.get("step_time")]
    return round(median(vals), 3) if vals else None


def _metric(res: dict, col: tuple) -> Optional[float]:
    _, bench, sub, key, scale, _, _ = col
    v = res.get(bench, {})
    v = v.get(sub, {}) if sub else v
    x = v.get(key)
    return None if x is None else float(x) * scale


def _fmt(x: Optional[float]) -> str:
    return "–" if x is None or x != x else f"{x:.2f}"


def markdown(doc: dict) -> str:
    """The results table (δ in %, AD / EPE in px) with each row's budget, time and switch."""
    s, rows = doc["settings"], doc["rows"]
    base = rows.get("paper", {}).get("metrics")
    lines = [f"# Table 2 ablations on this project's data ({s['steps']} steps, "
             f"{'quick' if s['quick'] else 'full'} benchmarks)", "",
             f"Last command: `{doc['command']}` (each row's own in results.json, `runner_command`)", "",
             f"Every trained row: {s['steps']} steps from `{s['init'] or 'scratch'}`, seed {s['seed']}, device "
             f"{s['device']}, shared overrides `{' '.join(s['common_overrides'] + s['extra_overrides'])}`. "
             "δ_avg in %, AD and EPE in px. \"better than paper\" counts the metrics on which the row beats the "
             "`paper` row (the paper's claim for every Table 2 switch: the full model is better, 0/5).", "",
             "| row | " + " | ".join(f"{c[0]} ({c[5]}) {'↑' if c[6] else '↓'}" for c in COLUMNS)
             + " | better than paper | steps | s/step | train wall s | eval wall s |",
             "|---|" + "---:|" * (len(COLUMNS) + 5)]
    for name in ROW_NAMES:
        r = rows.get(name)
        if r is None:
            continue
        m = r["metrics"]
        better = "—"
        if base and name not in ("paper", "init"):
            wins = [(m[c[0]] > base[c[0]]) if c[6] else (m[c[0]] < base[c[0]]) for c in COLUMNS
                    if m.get(c[0]) is not None and base.get(c[0]) is not None]
            better = f"{sum(wins)}/{len(wins)}"
        lines.append(f"| {name}: {r['label']} | " + " | ".join(_fmt(m.get(c[0])) for c in COLUMNS)
                     + f" | {better} | {r['trained_steps']} | {_fmt(r.get('median_step_seconds'))} | "
                     f"{r['train_seconds']:.0f} | {_fmt(r.get('eval_wall_seconds'))} |")
    lines += ["", "Rows (train command, then the switch relative to `paper`):", ""]
    for name in ROW_NAMES:
        r = rows.get(name)
        if r is not None and r.get("train_command"):
            lines.append(f"* `{name}`: switch `{r['switch']}`  \n  `{r['train_command']}`")
    any_bench = next(iter(rows.values()), {}).get("benchmark_settings", {})
    if any_bench:
        lines += ["", f"Benchmarks: `doduo eval flow{' --quick' if s['quick'] else ''}` "
                  f"({any_bench.get('machine', '')})."]
    return "\n".join(lines) + "\n"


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
    if args.init and not _abs(args.init).is_file():
        raise SystemExit(f"--init {args.init} not found")
    s = Settings(steps=args.steps, seed=args.seed, init=args.init, runs=args.runs, device=args.device,
                 checkpoint_every=args.checkpoint_every, extra=list(args.extra))
    rows = [ROW_BY_NAME[n] for n in ROW_NAMES if n in args.rows and not (n == "init" and not s.init)]
    for r in rows:  # fail fast on a bad override, before anything runs
        if r.config is not None:
            resolve(r, s)
    command = shlex.join([_rel(sys.executable), _rel(sys.argv[0]), *sys.argv[1:]])
    runner = Runner(s, args.quick, _abs(args.out), args.threads, command)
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

"""Trains and scores the ablation rows (several at once if asked), resumable, one locked run folder per row."""
from __future__ import annotations

import csv
import fcntl
import json
import os
import shlex
import signal
import subprocess
import threading
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from pathlib import Path
from statistics import median
from typing import Optional

from ablation_rows import (COMMON, ROOT, ROW_BY_NAME, ROW_NAMES, Row, Settings, abs_path, config_diff, eval_command,
                           fmt_diff, normalize, resolve, train_command)
from ablation_table import COLUMNS, fmt, markdown, metric

LOCK_NAME = ".ablations.lock"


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
        return {"config": normalize(to_dict(resolve(row, self.s))), "quick": self.quick}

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
            weights = abs_path(self.s.init)
            entry.update(trained_steps=0, train_seconds=0.0, train_command=None)
        else:
            cfg = resolve(row, self.s)
            weights = run / "model.safetensors"
            stored = run / "config.yaml"
            if stored.is_file():
                from doduo.train import load_config

                diff = config_diff(normalize(to_dict(load_config(stored))), normalize(to_dict(cfg)))
                if diff:
                    raise RuntimeError(f"{run} was trained with another configuration ({fmt_diff(diff)}); delete it "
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
                         switch=fmt_diff(config_diff(normalize(to_dict(resolve(ROW_BY_NAME["paper"], self.s))),
                                                      normalize(to_dict(cfg))), skip=("out_dir",)) or "—")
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
                     benchmark_settings={k: v for k, v in doc["settings"].items()}, record=doc.get("record"), scores=res,
                     metrics={col[0]: metric(res, col) for col in COLUMNS})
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
                    print(f"[ablations] {row.name}: done " + ", ".join(f"{k} {fmt(v)}" for k, v in m.items()), flush=True)
        return failed

    def _guarded(self, row: Row) -> Optional[str]:
        if self.stop.is_set():
            return "not started (stopped)"
        try:
            self.run_row(row)
            return None
        except Exception as e:  # noqa: BLE001 - one failed row must not stop the others
            return f"{type(e).__name__}: {e}"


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

"""The simulated goal-conditioned manipulation benchmark: episodes, success tables, JSON.

An episode: the task draws a seeded (start, goal) pair; each iteration renders the current view,
asks the policy for a pick-and-place towards the goal view and executes it, until the policy's
stopping criterion fires or ``max_iters`` actions were spent. Success is judged on the final state.
The pseudo-model ``"oracle"`` replaces the network by the simulator's exact flow (an upper bound
that shows each task is solvable by this policy).
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Optional, Sequence, Union

import numpy as np

from ..camera import transform
from ..sim import engine_version, mujoco
from .peg import PegTask
from .policy import CorrespondencePolicy, PolicyConfig
from .scene import Camera
from .tasks import Task, cloth_task, plush_task

TASKS: dict[str, Callable[[Camera], Task]] = {"cloth": cloth_task, "plush": plush_task, "peg": lambda cam: PegTask(camera=cam)}
ORACLE = "oracle"


def make_task(name: str, camera: Camera = Camera()) -> Task:
    """A benchmark task by name (``cloth``, ``plush``, ``peg``)."""
    if name not in TASKS:
        raise ValueError(f"unknown task {name!r}; choose from {', '.join(TASKS)} or 'all'")
    return TASKS[name](camera)


@dataclass
class EpisodeResult:
    """One episode: success, actions used, errors before/after (metres), wall time, per-step log."""

    task: str
    model: str
    seed: int
    success: bool
    iterations: int
    stopped: bool
    initial: dict
    final: dict
    seconds: float
    steps: list = field(default_factory=list)


def _step_log(action, outcome, evaluation) -> dict:
    return {"pick_px": [round(float(v), 2) for v in action.pick_px], "place_px": [round(float(v), 2) for v in action.place_px],
            "displacement_px": round(float(action.displacement_px), 3), "grasped": bool(outcome.grasped) if outcome else False,
            "errors": {k: round(v, 5) for k, v in evaluation.errors.items()}, "success": evaluation.success}


def run_episode(task: Task, policy: Optional[CorrespondencePolicy], seed: int, max_iters: int = 5, model_name: str = "",
                gif_path: Optional[Path] = None, oracle_config: PolicyConfig = PolicyConfig(),
                episode: Optional[tuple] = None) -> EpisodeResult:
    """Run one seeded episode.

    Args:
        task: the task.
        policy: the policy; None = the oracle (exact simulator flow, ``oracle_config`` settings).
        seed: episode seed (the same seed gives the same start and goal for every model).
        max_iters: action budget.
        model_name: label stored in the result.
        gif_path: where to write the rollout GIF (an MP4 of it is written beside it); None = no rollout.
        oracle_config: policy settings for the oracle.
        episode: a precomputed ``task.episode(seed)`` (start, goal), to share it between models.
    """
    from .rollout import RolloutRecorder

    t0 = time.perf_counter()
    start, goal = episode if episode is not None else task.episode(seed)
    goal_obs = task.observe(goal)
    oracle = CorrespondencePolicy(model=None, config=oracle_config) if policy is None else None  # type: ignore[arg-type]
    rec = RolloutRecorder(goal_obs.rgb) if gif_path else None
    record_every = max(1, int(round(0.08 / task.world.dt))) if rec else 0  # a rollout frame every 80 ms
    state, initial = start, task.evaluate(start, goal)
    log, stopped, used = [], False, 0
    for _ in range(max_iters):
        obs = task.observe(state)
        if policy is None:
            flow = task.oracle_flow(obs, state, goal)
            action = oracle.act_from_flow(flow, None, obs.depth, obs.intrinsics, obs.mask, goal_obs.depth, goal_obs.mask)
        else:
            action = policy.act(obs.rgb, obs.depth, goal_obs.rgb, obs.intrinsics, obs.mask, goal_obs.depth, goal_obs.mask)
        if rec:
            rec.add_decision(obs.rgb, action)
        if action.done or not action.valid:
            stopped = True
            log.append(_step_log(action, None, task.evaluate(state, goal)))
            break
        pick, place = (transform(np.asarray(p), obs.cam_to_world) for p in (action.pick_xyz, action.place_xyz))
        state, outcome = task.execute(state, pick, place, record_every=record_every)
        used += 1
        if rec:
            rec.add_motion([task.observe(f).rgb for f in outcome.frames])
        log.append(_step_log(action, outcome, task.evaluate(state, goal)))
    final = task.evaluate(state, goal)
    if rec:
        rec.add_final(task.observe(state).rgb, final.success)
        rec.save(gif_path)
        rec.save_mp4(Path(gif_path).with_suffix(".mp4"))
    return EpisodeResult(task=task.name, model=model_name, seed=int(seed), success=bool(final.success), iterations=used,
                         stopped=stopped, initial=initial.errors, final=final.errors,
                         seconds=round(time.perf_counter() - t0, 2), steps=log)


def load_model(name: str, device: str = "cpu", **options):
    """A correspondence model by registry name or weights file (``options``: :func:`doduo.load` options),
    or None for the ``oracle``."""
    if name == ORACLE:
        return None
    import doduo

    return doduo.load(name, device=device, **options)


def run_benchmark(models: Sequence[str], tasks: Sequence[Union[str, Task]], episodes: int = 10, max_iters: int = 5,
                  seed: int = 0, size: int = 256, config: PolicyConfig = PolicyConfig(), gif_dir: Optional[Path] = None,
                  device: str = "cpu", progress: Optional[Callable[[EpisodeResult], None]] = None,
                  options: Optional[Mapping[str, dict]] = None, argv: Optional[Sequence[str]] = None) -> dict:
    """Every model on every task for ``episodes`` seeded episodes (seeds ``seed .. seed+episodes-1``).

    ``tasks`` are names (built with a ``size`` x ``size`` camera) or :class:`Task` objects (used as they are);
    ``options`` maps a model name to further :func:`doduo.load` options for it (recorded in the settings).
    The models run one after the other through :func:`doduo.eval.harness.run_methods`.

    Returns:
        A JSON-serialisable dict: ``settings``, ``results[model][task]`` with ``successes``,
        ``episodes`` and the per-episode records, and ``record`` (:mod:`doduo.eval.record`; ``argv``:
        the command's words for it).
    """
    from ..eval.harness import run_methods
    from ..eval.record import RECORD_KEY, data_entry, make_record

    if size < 16:
        raise ValueError(f"size must be at least 16 pixels, got {size}")
    camera = Camera(size=(int(size), int(size)))
    built = {t.name: t for t in (make_task(t, camera) if isinstance(t, str) else t for t in tasks)}
    cache: dict = {}  # (task, seed) -> (start, goal), shared by all models

    def evaluate(m: str, model) -> dict:
        out = {}
        for t, task in built.items():
            rows = []
            for e in range(episodes):
                policy = None if model is None else CorrespondencePolicy(model, config, seed=seed + e)
                gif = Path(gif_dir) / f"{t}_{m}_ep{seed + e:02d}.gif" if gif_dir else None
                key = (t, seed + e)
                if key not in cache:
                    cache[key] = task.episode(seed + e)
                r = run_episode(task, policy, seed + e, max_iters, m, gif, config, episode=cache[key])
                rows.append(asdict(r))
                if progress:
                    progress(r)
            out[t] = {"successes": int(sum(r["success"] for r in rows)), "episodes": len(rows), "runs": rows}
        return out

    runs = run_methods(list(models), evaluate, device=device, options=options, load=load_model)
    results = {r.name: r.result for r in runs}
    settings = {"engine": engine_version(), "models": list(models), "tasks": list(built), "episodes": episodes,
                "max_iters": max_iters, "seed": seed, "size": size, "policy": asdict(config),
                "thresholds": {t: _threshold(task) for t, task in built.items()},
                "physics": {t: _physics(task) for t, task in built.items()},
                "weights_sha256": {r.name: r.weights["sha256"] for r in runs}}
    if any((options or {}).values()):
        settings["model_options"] = {m: dict(o) for m, o in options.items() if o}
    scenes = f"seeded MuJoCo episodes ({engine_version()}; seeds {seed}..{seed + episodes - 1}, {size} px)"
    data = {t: data_entry(f"doduo.manipulation task {t!r}, {scenes}") for t in built}
    record = make_record("manipulation", list(results), data, {r.name: r.weights for r in runs}, device, argv)
    return {"settings": settings, "results": results, RECORD_KEY: record}


def merge_reports(old: dict, new: dict) -> dict:
    """``old`` with ``new``'s models added or replaced (``--merge``): both must have run the same episodes.

    Raises:
        ValueError: the reports differ in their engine, tasks, episodes, budget, seed, image size, policy or physics.
    """
    from ..eval.record import RECORD_KEY, merge_records

    keys = ("engine", "tasks", "episodes", "max_iters", "seed", "size", "policy", "thresholds", "physics")
    diff = [k for k in keys if old.get("settings", {}).get(k) != new["settings"].get(k)]
    if diff:
        raise ValueError(f"cannot merge manipulation reports with other {', '.join(diff)}; rerun all models with the same "
                         "settings or drop --merge")
    models = list(old["settings"]["models"]) + [m for m in new["settings"]["models"] if m not in old["settings"]["models"]]
    settings = {**old["settings"], "models": models,
                "weights_sha256": {**old["settings"].get("weights_sha256", {}), **new["settings"]["weights_sha256"]}}
    opts = {**old["settings"].get("model_options", {}), **new["settings"].get("model_options", {})}
    if opts:
        settings["model_options"] = opts
    merged = {"settings": settings, "results": {**old["results"], **new["results"]}}
    if RECORD_KEY in new:
        merged[RECORD_KEY] = merge_records(old.get(RECORD_KEY), new[RECORD_KEY])
    return merged


def _physics(task: Task) -> dict:
    opt = task.world.model.opt
    return {"timestep": float(opt.timestep), "integrator": str(mujoco.mjtIntegrator(opt.integrator).name),
            "solver": str(mujoco.mjtSolver(opt.solver).name), "iterations": int(opt.iterations),
            "gripper": asdict(task.grasp)}


def _threshold(task: Task) -> dict:
    if isinstance(task, PegTask):
        return {"clearance_m": task.geometry.clearance, "inserted_below_m": 0.5 * task.geometry.block_height}
    return {"chamfer_m": getattr(task, "threshold", None)}


def format_table(report: dict) -> str:
    """The success table in the paper's format (successes / episodes per task), as Markdown."""
    tasks = report["settings"]["tasks"]
    names = {"cloth": "Cloth", "plush": "Plush", "peg": "Peg Insertion"}
    lines = ["| Method | " + " | ".join(names.get(t, t) for t in tasks) + " |", "|---" * (len(tasks) + 1) + "|"]
    for m, per_task in report["results"].items():
        cells = [f"{per_task[t]['successes']}/{per_task[t]['episodes']}" for t in tasks]
        lines.append(f"| {m} | " + " | ".join(cells) + " |")
    return "\n".join(lines)

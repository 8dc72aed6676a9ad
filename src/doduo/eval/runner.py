"""Evaluate a model on a TAP-Vid dataset: progress bar, per-video and mean results, resumable.

Besides the scores, the predictions themselves can be saved (``predictions_path``): one ``.npz``
with, for every video ``NAME``, the arrays ``NAME/query_points``, ``NAME/tracks``,
``NAME/occluded``, ``NAME/visible``, ``NAME/confidence``, ``NAME/fb_error``, ``NAME/visible_call`` (TAP-Vid layout, see
:func:`doduo.eval.tapvid_protocol.prediction_arrays`), plus ``names`` (video order) and ``resolution``
(the raster ``(H, W)``). :func:`load_predictions` reads it back.
"""
from __future__ import annotations

import glob
import json
import os
import re
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Optional, Sequence, Union

import numpy as np
from tqdm.auto import tqdm

from ..atomic import atomic_write
from ..distributed import Group, World
from ..interface import CorrespondenceModel
from .fingerprint import data_sha256, file_sha256, model_sha256
from .record import RECORD_KEY, data_entry, make_record, weights_entry
from .tapvid_protocol import ProtocolConfig, evaluate_video
from .resume import ResumeFile, write_json_atomic
from .tapvid import load_tapvid_pickle, prepare_video


def mean_scores(per_video: dict[str, dict]) -> dict[str, float]:
    """Mean over videos of every numeric score (NaNs ignored; counts are summed)."""
    keys = sorted({k for r in per_video.values() for k in r})
    out: dict[str, float] = {}
    for k in keys:
        vals = np.array([r[k] for r in per_video.values() if k in r], dtype=np.float64)
        if k.startswith("n_") or k == "seconds":
            out[k] = float(np.nansum(vals))
        elif np.isfinite(vals).any():
            out[k] = float(np.nanmean(vals))
    return out


@dataclass
class ShardResult:
    """One process's share of a run (see :func:`evaluate_shard`).

    Attributes:
        config: the run's description (the same in every shard; no rank in it).
        per_video: ``{name: scores}`` of this shard's videos, in run order.
        predictions: ``{name: prediction_arrays}`` of the same videos (empty without ``predictions_path``).
    """

    config: dict
    per_video: dict[str, dict]
    predictions: dict[str, dict]


def shard_names(names: Sequence[str], rank: int, world_size: int) -> list[str]:
    """The videos process ``rank`` of ``world_size`` evaluates: every ``world_size``-th, from ``rank``.

    Round robin, so neighbouring videos (often of similar length) spread over the processes.
    """
    if world_size < 1 or not 0 <= rank < world_size:
        raise ValueError(f"rank {rank} is not in [0, {world_size})")
    return list(names)[rank::world_size]


def evaluate_shard(
    model: CorrespondenceModel,
    data: Union[str, os.PathLike, dict],
    config: Optional[ProtocolConfig] = None,
    resolution: tuple[int, int] = (256, 256),
    resume_path: Optional[Union[str, os.PathLike]] = None,
    progress: bool = True,
    model_name: str = "",
    max_videos: Optional[int] = None,
    predictions_path: Optional[Union[str, os.PathLike]] = None,
    rank: int = 0,
    world_size: int = 1,
    resume_from: Sequence[Union[str, os.PathLike]] = (),
) -> ShardResult:
    """Evaluate the videos of one shard (:func:`shard_names`); arguments as :func:`evaluate_tapvid`.

    ``resume_path`` is this shard's own sidecar. ``resume_from`` names further sidecars (other
    ranks', or those of a run with another number of processes) whose finished videos of the same
    config are reused too, so a run resumes whatever the number of processes before and now.
    """
    config = config or ProtocolConfig()
    if max_videos is not None and max_videos < 1:
        raise ValueError(f"max_videos must be >= 1, got {max_videos}")
    if isinstance(data, (str, os.PathLike)):
        source = str(Path(data).resolve())
        digest = file_sha256(data)
        data = load_tapvid_pickle(data)
    else:
        source = "<in-memory>"
        digest = data_sha256(data)
    names = list(data)[: max_videos or None]
    check_evaluable(data, names, source)
    run_config = {"model": model_name, "data": source, "resolution": list(resolution), "videos": names,
                  "data_sha256": digest, "weights_sha256": model_sha256(model),
                  **{k: (list(map(list, v)) if k == "gap_buckets" else v) for k, v in vars(config).items()}}
    store = ResumeFile(resume_path, run_config) if resume_path else None
    done: dict[str, dict] = {}
    for other in resume_from:
        if resume_path is None or Path(other).resolve() != Path(resume_path).resolve():
            done.update(ResumeFile(other, run_config).items)
    if store is not None:
        done.update(store.items)
    resumable = store is not None
    tag = json.dumps(json.loads(json.dumps(run_config)), sort_keys=True)  # parts from another config are not reused
    parts = _parts_dir(predictions_path) if (predictions_path is not None and resumable) else None
    index = {name: i for i, name in enumerate(names)}
    mine = shard_names(names, rank, world_size)
    per_video: dict[str, dict] = {}
    predictions: dict[str, dict] = {}
    for name in tqdm(mine, desc="tapvid" if world_size == 1 else f"tapvid rank {rank}/{world_size}", unit="video",
                     disable=not progress):
        part = parts / f"{index[name]}.npz" if parts is not None else None
        if name in done:
            record = None if predictions_path is None else _read_part(part, tag)
            if predictions_path is None or record is not None:
                per_video[name] = done[name]
                if record is not None:
                    predictions[name] = record
                if store is not None and name not in store:
                    store.add(name, done[name])  # taken over from another shard's sidecar
                continue  # else: scores without predictions (an older run): evaluate again
        video = prepare_video(name, data[name], config.query_mode, resolution)
        if predictions_path is None:
            per_video[name] = evaluate_video(model, video, config, progress=progress)
        else:
            record = {}
            per_video[name] = evaluate_video(model, video, config, progress=progress, record=record)
            predictions[name] = record
            if part is not None:
                _write_npz_atomic(part, {**record, "config": np.array(tag)})
        if store is not None:
            store.add(name, per_video[name])
    return ShardResult(config=run_config, per_video=per_video, predictions=predictions)


def check_evaluable(data: dict[str, dict], names: Sequence[str], source: str) -> None:
    """Raise a ValueError when ``names`` of ``data`` hold nothing to score (no videos, or no visible point)."""
    if not names:
        raise ValueError(f"{source} holds no videos: nothing to evaluate")
    visible = sum(int((~np.asarray(data[n]["occluded"], dtype=bool)).any(axis=1).sum()) for n in names)
    if visible == 0:
        raise ValueError(f"{source}: every track of the {len(names)} video(s) is occluded in every frame, so there is "
                         "no query point to evaluate (check the 'occluded' arrays: True means hidden)")


def merge_shards(shards: Sequence[ShardResult]) -> tuple[dict, dict[str, dict]]:
    """Results ``{"config", "per_video", "mean"}`` and predictions of a whole run from its shards.

    Videos come in the run's order whatever the sharding, so the merge of any number of shards
    equals a single-process run (the per-video wall times aside).
    """
    if not shards:
        raise ValueError("no shards to merge")
    run_config = shards[0].config
    if any(s.config != run_config for s in shards[1:]):
        raise ValueError("the shards come from runs with different configs")
    scores = {k: v for s in shards for k, v in s.per_video.items()}
    preds = {k: v for s in shards for k, v in s.predictions.items()}
    missing = [n for n in run_config["videos"] if n not in scores]
    if missing:
        raise ValueError(f"{len(missing)} videos are in no shard, e.g. {missing[0]!r}")
    per_video = {n: scores[n] for n in run_config["videos"]}
    predictions = {n: preds[n] for n in run_config["videos"] if n in preds}
    return {"config": run_config, "per_video": per_video, "mean": mean_scores(per_video)}, predictions


def evaluate_tapvid(
    model: CorrespondenceModel,
    data: Union[str, os.PathLike, dict],
    config: Optional[ProtocolConfig] = None,
    resolution: tuple[int, int] = (256, 256),
    out: Optional[Union[str, os.PathLike]] = None,
    progress: bool = True,
    model_name: str = "",
    max_videos: Optional[int] = None,
    predictions_path: Optional[Union[str, os.PathLike]] = None,
    world: Optional[World] = None,
) -> Optional[dict]:
    """Run the TAP-Vid protocol on every video: in one process, or sharded over ``world``'s processes
    (``torchrun``: :func:`doduo.distributed.world_from_env`), merged on rank 0.

    Args:
        model: the model to evaluate (on this process's device).
        data: a TAP-Vid pickle path or an already loaded ``{name: entry}`` dict (normalized points).
        config: protocol settings (default :class:`ProtocolConfig`).
        resolution: evaluation raster ``(H, W)``.
        out: the results JSON that rank 0 writes; the run is then resumable: each process keeps its finished
            videos in a sidecar (:func:`partial_path`) whatever number of processes ran before, and the
            sidecars go once the results are written. None: nothing written, not resumable.
        progress: show tqdm bars (rank 0).
        model_name: stored in the results.
        max_videos: evaluate only the first videos (quick checks).
        predictions_path: also write the predicted tracks and visibility here (``.npz``, see the module
            docstring); in a resumable run each video's predictions wait in ``<predictions_path>.parts``.
        world: the processes (default: this one alone).

    Returns:
        On rank 0 ``{"config": ..., "per_video": {name: scores}, "mean": scores, "record": ...}`` (see
        :func:`doduo.eval.tapvid_protocol.score_video` for the keys, :func:`run_record` for the record);
        None on the other ranks.
    """
    world = world or World()
    partial = None if out is None else partial_path(out, world.rank if world.distributed else None)
    with Group(world) as group:
        shard = evaluate_shard(model, data, config, resolution, resume_path=partial, progress=progress and world.rank == 0,
                               model_name=model_name, max_videos=max_videos, predictions_path=predictions_path,
                               rank=world.rank, world_size=world.size, resume_from=sidecars(out) if out is not None else ())
        shards = group.gather(shard)  # rank 0: every shard; the others: None
        results = None
        if world.rank == 0:
            results, predictions = merge_shards(shards)
            results[RECORD_KEY] = run_record(results["config"], str(getattr(model, "device", "cpu")))
            if out is not None:
                save_results(results, out)
            if predictions_path is not None:
                save_predictions(predictions_path, predictions, resolution)
        group.barrier()  # the merged files are written: the sidecars and parts can go
        if partial is not None:
            partial.unlink(missing_ok=True)
            if world.rank == 0:
                for other in sidecars(out):
                    other.unlink(missing_ok=True)
        if predictions_path is not None:
            remove_prediction_parts(predictions_path)
    return results


def partial_path(out: Union[str, os.PathLike], rank: Optional[int] = None) -> Path:
    """The resume sidecar of results file ``OUT``: ``OUT.partial.json``, or ``OUT.partial.rank{R}.json`` for
    process ``rank`` of a distributed run."""
    out = Path(out)
    return out.with_name(out.stem + (".partial.json" if rank is None else f".partial.rank{rank}.json"))


def sidecars(out: Union[str, os.PathLike]) -> list[Path]:
    """Every resume sidecar of ``OUT`` there is (single-process and per-rank), whichever run left it."""
    out = Path(out)
    found = [p for p in out.parent.glob(glob.escape(out.stem) + ".partial*.json")
             if p.name == out.stem + ".partial.json" or re.fullmatch(re.escape(out.stem) + r"\.partial\.rank\d+\.json", p.name)]
    return sorted(found)


def run_record(config: dict, device: str = "cpu", argv: Optional[Sequence[str]] = None) -> dict:
    """The :mod:`doduo.eval.record` block of a TAP-Vid run of ``config`` (a :class:`ShardResult`'s): its one
    method, its data file (or in-memory data) with the config's sha256, the model's weights and fingerprint."""
    name = config["model"] or "<model>"
    data = {Path(config["data"]).name if config["data"] != "<in-memory>" else "in-memory": data_entry(config["data"], config["data_sha256"])}
    weights = {name: {**weights_entry(config["model"]), "model_sha256": config["weights_sha256"]}}
    return make_record("tapvid", [name], data, weights, device, argv)


def _parts_dir(predictions_path: Union[str, os.PathLike]) -> Path:
    path = Path(predictions_path)
    return path.with_name(path.name + ".parts")


def _write_npz_atomic(path: Path, arrays: dict) -> None:
    with atomic_write(path) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, **arrays)


def _read_part(path: Optional[Path], tag: str) -> Optional[dict]:
    if path is None or not path.is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as z:
            if str(z["config"]) != tag:
                return None
            return {k: z[k] for k in z.files if k != "config"}
    except (OSError, ValueError, KeyError):
        return None  # a damaged part: evaluate that video again


def save_predictions(path: Union[str, os.PathLike], predictions: dict[str, dict], resolution: tuple[int, int]) -> Path:
    """Write ``{name: prediction_arrays}`` to one ``.npz`` (atomic; layout in the module docstring)."""
    arrays = {f"{name}/{key}": value for name, rec in predictions.items() for key, value in rec.items()}
    arrays["names"] = np.array(list(predictions), dtype=str)
    arrays["resolution"] = np.array(resolution, dtype=np.int64)
    _write_npz_atomic(Path(path), arrays)
    return Path(path)


def load_predictions(path: Union[str, os.PathLike]) -> dict[str, dict[str, np.ndarray]]:
    """Read a predictions file back: ``{name: {'query_points', 'tracks', 'occluded', 'visible', ...}}`` in video order."""
    with np.load(path, allow_pickle=False) as z:
        names = [str(n) for n in z["names"]]
        out: dict[str, dict[str, np.ndarray]] = {n: {} for n in names}
        for key in z.files:
            name, sep, field = key.rpartition("/")
            if sep and name in out:
                out[name][field] = z[key]
    return out


def remove_prediction_parts(predictions_path: Union[str, os.PathLike]) -> None:
    """Delete the per-video parts folder of a finished run (see ``predictions_path``)."""
    shutil.rmtree(_parts_dir(predictions_path), ignore_errors=True)


def save_results(results: dict, path: Union[str, os.PathLike]) -> None:
    """Write results JSON atomically."""
    write_json_atomic(path, results)

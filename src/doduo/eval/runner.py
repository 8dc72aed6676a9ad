"""Evaluate a model on a TAP-Vid dataset: progress bar, per-video and mean results, resumable.

Besides the scores, the predictions themselves can be saved (``predictions_path``): one ``.npz``
with, for every video ``NAME``, the arrays ``NAME/query_points``, ``NAME/tracks``,
``NAME/occluded``, ``NAME/visible``, ``NAME/confidence``, ``NAME/fb_error`` (TAP-Vid layout, see
:func:`doduo.eval.protocol.prediction_arrays`), plus ``names`` (video order) and ``resolution``
(the raster ``(H, W)``). :func:`load_predictions` reads it back.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Optional, Union

import numpy as np
from tqdm.auto import tqdm

from ..base import CorrespondenceModel
from .protocol import ProtocolConfig, evaluate_video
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


def evaluate_tapvid(
    model: CorrespondenceModel,
    data: Union[str, os.PathLike, dict],
    config: Optional[ProtocolConfig] = None,
    resolution: tuple[int, int] = (256, 256),
    resume_path: Optional[Union[str, os.PathLike]] = None,
    progress: bool = True,
    model_name: str = "",
    max_videos: Optional[int] = None,
    predictions_path: Optional[Union[str, os.PathLike]] = None,
) -> dict:
    """Run the TAP-Vid protocol on every video.

    Args:
        model: the model to evaluate.
        data: a TAP-Vid pickle path or an already loaded ``{name: entry}`` dict (normalized points).
        config: protocol settings (default :class:`ProtocolConfig`).
        resolution: evaluation raster ``(H, W)``.
        resume_path: sidecar file for resumable runs (None = not resumable).
        progress: show tqdm bars.
        model_name: stored in the results.
        max_videos: evaluate only the first videos (quick checks).
        predictions_path: also write the predicted tracks and visibility here (``.npz``, see the
            module docstring). With ``resume_path``, each video's predictions are kept in the folder
            ``<predictions_path>.parts`` as it finishes, so a resumed run still saves them all;
            :func:`remove_prediction_parts` deletes that folder.

    Returns:
        ``{"config": ..., "per_video": {name: scores}, "mean": scores}`` (see
        :func:`doduo.eval.protocol.score_video` for the keys).
    """
    config = config or ProtocolConfig()
    if isinstance(data, (str, os.PathLike)):
        source = str(Path(data).resolve())
        data = load_tapvid_pickle(data)
    else:
        source = "<in-memory>"
    names = list(data)[: max_videos or None]
    run_config = {"model": model_name, "data": source, "resolution": list(resolution), "videos": names,
                  **{k: (list(map(list, v)) if k == "gap_buckets" else v) for k, v in vars(config).items()}}
    store = ResumeFile(resume_path, run_config) if resume_path else None
    tag = json.dumps(json.loads(json.dumps(run_config)), sort_keys=True)  # parts from another config are not reused
    parts = _parts_dir(predictions_path) if (predictions_path is not None and store is not None) else None
    per_video: dict[str, dict] = {}
    predictions: dict[str, dict] = {}
    for i, name in enumerate(tqdm(names, desc="tapvid", unit="video", disable=not progress)):
        part = parts / f"{i}.npz" if parts is not None else None
        if store is not None and name in store:
            if predictions_path is None:
                per_video[name] = store.items[name]
                continue
            record = _read_part(part, tag)
            if record is not None:
                per_video[name], predictions[name] = store.items[name], record
                continue  # else: scores without predictions (an older run): evaluate again
        video = prepare_video(name, data[name], config.query_mode, resolution)
        if predictions_path is None:
            per_video[name] = evaluate_video(model, video, config, progress=progress)
        else:
            record: dict = {}
            per_video[name] = evaluate_video(model, video, config, progress=progress, record=record)
            predictions[name] = record
            if part is not None:
                _write_npz_atomic(part, {**record, "config": np.array(tag)})
        if store is not None:
            store.add(name, per_video[name])
    if predictions_path is not None:
        save_predictions(predictions_path, predictions, resolution)
    return {"config": run_config, "per_video": per_video, "mean": mean_scores(per_video)}


def _parts_dir(predictions_path: Union[str, os.PathLike]) -> Path:
    path = Path(predictions_path)
    return path.with_name(path.name + ".parts")


def _write_npz_atomic(path: Path, arrays: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez_compressed(f, **arrays)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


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

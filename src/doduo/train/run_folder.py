"""A run folder's protection: a new run never overwrites an old one, a resume never rewrites its record.

* ``doduo train run`` into a folder that holds a run (:data:`RUN_FILES`) refuses unless the run is
  resumed (``--resume``) or explicitly replaced (``--overwrite``, which deletes only that run's
  files: :data:`RUN_FILES`, :data:`RUN_EXTRAS` and the config records).
* ``--resume`` compares the config with the one the run was trained with (its latest record) and
  refuses when they differ; with ``--allow-config-change`` the new config is written beside the
  old record as ``config.resume_step{N}.yaml`` and ``config.yaml`` is never rewritten.
* The files the run reads besides its data are fingerprinted when it starts (:data:`INPUTS`: the
  sha256 of ``model.init`` and, with ``loss.distill``, of the teacher). A resume refuses when the teacher
  file changed (the labels of the steps still to come would come from another model); ``model.init``
  only matters at step 0 and is recorded for the run's provenance.
* Temporary files a killed process left (``.last.pt.tmp*``, ...) are removed on start and resume.
"""
from __future__ import annotations

import json
import os
import re
import shutil
from pathlib import Path
from typing import Any, Union

from ..atomic import atomic_write, remove_stale_temps
from ..eval.fingerprint import file_sha256
from .config import TrainConfig, load_config, save_config, to_dict

RUN_FILES = ("last.pt", "metrics.csv", "model.safetensors")  # their presence means "a run lives here"
RUN_EXTRAS = ("model.json", "tb", "snapshots", "inputs.json")
RECORD = "config.yaml"
INPUTS = "inputs.json"  # {setting: {"path", "sha256"}} of the files the run reads besides its data
EXECUTION_KEYS = ("progress", "threads", "out_dir")  # may differ on resume: they do not change what is trained
_RESUME_RECORD = re.compile(r"config\.resume_step(\d+)\.yaml")


class RunFolderError(ValueError):
    """A run folder that cannot be used as asked (an old run in the way, a changed config)."""


def existing_run(out_dir: Union[str, os.PathLike]) -> list[str]:
    """The files of :data:`RUN_FILES` present in ``out_dir``."""
    return [n for n in RUN_FILES if (Path(out_dir) / n).exists()]


def config_record(out_dir: Union[str, os.PathLike]) -> Path:
    """The config the latest steps of the run were trained with: the newest resume record, else ``config.yaml``."""
    out = Path(out_dir)
    records = sorted((int(m.group(1)), p) for p in out.glob("config.resume_step*.yaml")
                     if (m := _RESUME_RECORD.fullmatch(p.name)))
    return records[-1][1] if records else out / RECORD


def _flat(d: dict, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[prefix + k] = v
    return out


def config_changes(out_dir: Union[str, os.PathLike], cfg: TrainConfig) -> list[str]:
    """``key: old -> new`` for every training setting that differs from the run's record (none without one)."""
    record = config_record(out_dir)
    if not record.is_file():
        return []
    try:
        old = _flat(to_dict(load_config(record)))
    except (ValueError, OSError) as exc:
        raise RunFolderError(f"cannot read the run's config record {record} ({exc}); restore it, or start a new "
                             "run in another out_dir") from None
    new = _flat(to_dict(cfg))
    keys = sorted(set(old) | set(new))
    return [f"{k}: {old.get(k)!r} -> {new.get(k)!r}" for k in keys
            if old.get(k) != new.get(k) and k not in EXECUTION_KEYS]


def input_files(cfg: TrainConfig) -> dict[str, str]:
    """The weights files the run reads besides its data, by setting: ``model.init`` and the teacher."""
    files = {"model.init": cfg.model.init} if cfg.model.init else {}
    if cfg.loss.distill > 0 and (cfg.loss.teacher or cfg.model.init):
        files["loss.teacher"] = cfg.loss.teacher or cfg.model.init
    return files


def input_digests(cfg: TrainConfig) -> dict[str, dict[str, str]]:
    """``{setting: {"path", "sha256"}}`` for :func:`input_files` (files that do not exist are left out)."""
    return {k: {"path": str(v), "sha256": file_sha256(v)} for k, v in input_files(cfg).items() if Path(v).is_file()}


def teacher_changed(out_dir: Union[str, os.PathLike], cfg: TrainConfig) -> "str | None":
    """Why the run in ``out_dir`` may not resume with ``cfg``'s teacher (None when it may: same file, no
    teacher, or a run recorded before fingerprints were kept)."""
    record = Path(out_dir) / INPUTS
    if "loss.teacher" not in input_files(cfg) or not record.is_file():
        return None
    try:
        old = json.loads(record.read_text()).get("loss.teacher")
    except (ValueError, OSError) as exc:
        return f"cannot read {record} ({exc}); restore it, or start a new run in another out_dir"
    if old is None:
        return None
    path = input_files(cfg)["loss.teacher"]
    now = file_sha256(path) if Path(path).is_file() else "missing"
    if now == old["sha256"]:
        return None
    return (f"the teacher {path} is not the file the run started with (sha256 {old['sha256'][:12]}..., now "
            f"{now[:12]}...); put that file back (or set loss.teacher to a copy of it) and resume")


def check_run_folder(out_dir: Union[str, os.PathLike], cfg: TrainConfig, resume: bool, overwrite: bool = False,
                     allow_config_change: bool = False) -> list[str]:
    """Raise :class:`RunFolderError` unless the run may start as asked; returns the accepted config changes.

    Reads only (every process of a distributed run may call it).
    """
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise RunFolderError(f"out_dir {out} exists and is not a folder")
    if resume and overwrite:
        raise RunFolderError("--resume continues a run and --overwrite replaces it: give one of them")
    if resume:
        changes = config_changes(out, cfg)
        if changes and not allow_config_change:
            shown = "; ".join(changes[:4]) + (f"; ... ({len(changes)} in all)" if len(changes) > 4 else "")
            raise RunFolderError(f"--resume: the config differs from the one {out} was trained with ({shown}); resume "
                                 "with that config, or add --allow-config-change to go on with the new one")
        if (why := teacher_changed(out, cfg)) is not None:
            raise RunFolderError(f"--resume: {why}")
        return changes
    found = existing_run(out)
    if found and not overwrite:
        raise RunFolderError(f"{out} already holds a run ({', '.join(found)}): continue it with --resume, replace it "
                             "with --overwrite (deletes that run's files), or set another out_dir")
    return []


def start_run_folder(out_dir: Union[str, os.PathLike], cfg: TrainConfig, resume: bool, overwrite: bool,
                     changes: list[str], step: int) -> None:
    """Prepare the folder (main process only): clear an overwritten run and stale temporaries, write the record."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if overwrite and not resume:
        for name in RUN_FILES + RUN_EXTRAS + (RECORD,):
            p = out / name
            if p.is_dir():
                shutil.rmtree(p)
            elif p.exists():
                p.unlink()
        for p in out.glob("config.resume_step*.yaml"):
            p.unlink()
    remove_stale_temps(out)
    remove_stale_temps(out / "snapshots")
    if not resume:  # fingerprinted once, when the run starts (a resume cannot know what an older run read)
        with atomic_write(out / INPUTS) as tmp:
            Path(tmp).write_text(json.dumps(input_digests(cfg), indent=1))
    (out / "metrics.csv.tmp").unlink(missing_ok=True)  # the name older versions used
    if resume and not changes and (out / RECORD).is_file():
        return  # the record stays as written when the run started
    target = out / (f"config.resume_step{step:06d}.yaml" if resume and changes else RECORD)
    with atomic_write(target) as tmp:
        save_config(cfg, tmp)

"""The common block every benchmark report carries under the key ``"record"``: what was measured, on what, where, how.

Every report writer (``doduo eval flow``, ``tapvid``, ``articulation``, ``manipulation``) adds
:func:`make_record`'s dict under :data:`RECORD_KEY`, beside its own keys::

    {"benchmark": "flow", "methods": ["zero", "doduo"],
     "data": {"motorcycle": {"source": "skimage.data.stereo_motorcycle", "sha256": "..."}},
     "weights": {"doduo": {"file": "doduo_dinov2s14.safetensors", "sha256": "...", "model_sha256": "..."}},
     "machine": {"platform": ..., "cpu": ..., "cpu_count": 2, "torch_threads": 1, "torch": "2.5.1", "device": "cpu",
                 "load_average": [1.2, 1.1, 0.9]},
     "command": "doduo eval flow --methods zero doduo --json out.json", "date": "2025-01-01T12:00:00+00:00"}

A report merged from several runs (``--merge``) keeps the last run's record with the methods,
weights and data of all of them, and the earlier runs' own blocks under ``merged_from``.
"""
from __future__ import annotations

import os
import platform
import shlex
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping, Optional, Sequence

RECORD_KEY = "record"


def cpu_name() -> str:
    """The processor's model name (Linux: ``/proc/cpuinfo``), else :func:`platform.processor`, else the architecture."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info(device: str = "cpu") -> dict:
    """The machine a run measured on: platform, CPU, core count, torch threads and version, device, load average.

    ``device`` is the torch device the methods ran on; a CUDA device adds its name (``gpu``).
    """
    import torch

    out = {"platform": platform.platform(), "cpu": cpu_name(), "cpu_count": os.cpu_count(),
           "torch_threads": torch.get_num_threads(), "torch": torch.__version__, "device": str(device)}
    if str(device).startswith("cuda") and torch.cuda.is_available():
        out["gpu"] = torch.cuda.get_device_name(torch.device(device))
    try:
        out["load_average"] = [round(v, 2) for v in os.getloadavg()]
    except OSError:  # not available on this platform
        out["load_average"] = None
    return out


def command_line(argv: Optional[Sequence[str]] = None) -> str:
    """The command that made a report, as one shell line (``argv``: default the process's ``sys.argv``).

    The program is named as it was called: ``doduo`` for the console script, ``python -m doduo``
    for the module, a script path relative to the working folder when it lies inside it.
    """
    argv = list(sys.argv if argv is None else argv)
    if not argv:
        return ""
    prog = Path(argv[0])
    if prog.name == "__main__.py" and prog.parent.name == "doduo":
        head = ["python", "-m", "doduo"]
    elif prog.name == "doduo":
        head = ["doduo"]
    else:
        try:
            head = [str(prog.resolve().relative_to(Path.cwd().resolve()))]
        except ValueError:
            head = [str(prog)]
    return shlex.join([*head, *map(str, argv[1:])])


def weights_entry(name: str, model: object = None) -> dict:
    """``{"file", "sha256"}`` of the weights file behind method ``name`` (None for both where no file stands
    behind it: baselines, downloaded weights, pseudo-methods), plus ``model_sha256`` (the loaded model's
    fingerprint, :func:`doduo.eval.fingerprint.model_sha256`) when ``model`` is given."""
    from ..pretrained import weights_file
    from .fingerprint import file_sha256, model_sha256

    path = weights_file(name)
    out = {"file": path.name if path is not None else None, "sha256": file_sha256(path) if path is not None else None}
    if model is not None:
        out["model_sha256"] = model_sha256(model)
    return out


def data_entry(source: str, sha256: Optional[str] = None) -> dict:
    """One ``data`` item of a record: where the data came from and, where it is a file or in-memory arrays, its sha256."""
    return {"source": str(source), "sha256": sha256}


def make_record(benchmark: str, methods: Sequence[str], data: Mapping[str, dict],
                weights: Optional[Mapping[str, dict]] = None, device: str = "cpu",
                argv: Optional[Sequence[str]] = None) -> dict:
    """The record block of a report (fields in the module docstring).

    Args:
        benchmark: the benchmark's name (``flow``, ``tapvid``, ``articulation``, ``manipulation``).
        methods: the methods (results keys) the report holds, in order.
        data: ``{name: data_entry(...)}`` of what they were measured on.
        weights: ``{method: weights_entry(...)}``; methods missing from it get :func:`weights_entry` of their name.
        device: the torch device the methods ran on.
        argv: the command's words (default ``sys.argv``).
    """
    weights = dict(weights or {})
    return {"benchmark": benchmark, "methods": list(methods), "data": {k: dict(v) for k, v in data.items()},
            "weights": {m: dict(weights[m]) if m in weights else weights_entry(m) for m in methods},
            "machine": machine_info(device), "command": command_line(argv),
            "date": datetime.now(timezone.utc).isoformat(timespec="seconds")}


def merge_records(old: Optional[dict], new: dict) -> dict:
    """The record of ``old``'s report with ``new``'s methods added or replaced (see the module docstring).

    ``old`` may be None (a report written before records existed): then ``new`` alone.
    """
    if not old:
        return dict(new)
    methods = list(old["methods"]) + [m for m in new["methods"] if m not in old["methods"]]
    earlier = {k: v for k, v in old.items() if k != "merged_from"}
    return {**new, "methods": methods, "data": {**old.get("data", {}), **new["data"]},
            "weights": {**old.get("weights", {}), **new["weights"]},
            "merged_from": [*old.get("merged_from", []), earlier]}

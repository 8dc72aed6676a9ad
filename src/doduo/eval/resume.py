"""Resumable result files: finished items are saved atomically after each one.

A sidecar JSON file ``{"config": ..., "items": {name: result}}`` is rewritten (write to a temporary
file, then ``os.replace``) after every finished item, so a killed run loses at most the item in
progress and a rerun with the same config skips what is done.
"""
from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, Union

from ..atomic import atomic_write


def write_json_atomic(path: Union[str, os.PathLike], obj: Any) -> None:
    """Write ``obj`` as JSON to ``path`` atomically (readers never see a partial file)."""
    with atomic_write(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=1, sort_keys=False))


class ResumeFile:
    """Per-item results of one run, persisted in ``path``.

    Args:
        path: the sidecar file.
        config: JSON-able description of the run; stored items are reused only when it matches.
    """

    def __init__(self, path: Union[str, os.PathLike], config: dict):
        self.path = Path(path)
        self.config = json.loads(json.dumps(config))  # normalize (tuples -> lists)
        self.items: dict[str, Any] = {}
        if self.path.is_file():
            try:
                stored = json.loads(self.path.read_text())
            except json.JSONDecodeError:
                stored = {}
            if stored.get("config") == self.config:
                self.items = dict(stored.get("items", {}))

    def __contains__(self, name: str) -> bool:
        return name in self.items

    def add(self, name: str, result: Any) -> None:
        """Record a finished item and save at once."""
        self.items[name] = result
        write_json_atomic(self.path, {"config": self.config, "items": self.items})

    def remove(self) -> None:
        """Delete the sidecar (after the final results are written)."""
        if self.path.is_file():
            self.path.unlink()

"""Atomic file writes: write a temporary file beside the target, then ``os.replace`` it into place.

A reader (or a run resumed after ``kill -9``) sees either the old file or the new one, never a
partial one. Temporary files are named ``.<name>.tmp<random>`` in the target's folder;
:func:`remove_stale_temps` deletes those a killed process left behind.
"""
from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import Iterator, Union

PathLike = Union[str, os.PathLike]


def temp_prefix(path: PathLike) -> str:
    """The name prefix of ``path``'s temporary files (``.<name>.tmp``)."""
    return f".{Path(path).name}.tmp"


@contextlib.contextmanager
def atomic_write(path: PathLike) -> Iterator[Path]:
    """Yield a temporary path to write; on success it replaces ``path`` atomically, on error it is removed.

    >>> with atomic_write("out/result.json") as tmp:
    ...     tmp.write_text("{}")
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f"{temp_prefix(path)}{os.getpid()}.{secrets.token_hex(4)}")
    os.close(os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))  # the umask applies, as for open()
    mode = tmp.stat().st_mode & 0o777
    try:
        yield tmp
        os.chmod(tmp, mode)  # writers that recreate the file (safetensors' save_file: 0600) keep the umask's mode
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def remove_stale_temps(folder: PathLike, names: tuple[str, ...] = ()) -> list[Path]:
    """Delete temporary files of :func:`atomic_write` in ``folder`` (only those of ``names`` when given).

    Call it when nothing else writes into ``folder`` (a run starting or resuming). Returns what was removed.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return []
    removed = []
    for p in folder.glob(".*.tmp*"):
        stem = p.name[1:].split(".tmp", 1)[0]
        if p.is_file() and (not names or stem in names):
            p.unlink()
            removed.append(p)
    return removed

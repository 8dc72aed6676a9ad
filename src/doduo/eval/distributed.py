"""TAP-Vid evaluation over several processes and machines (``torchrun ... -m doduo eval tapvid``).

Each process evaluates every ``WORLD_SIZE``-th video from its ``RANK``
(:func:`doduo.eval.runner.shard_names`), keeps its own resumable sidecar
(``OUT.partial.rank{R}.json``), and sends its per-video scores and predictions to rank 0
(``torch.distributed`` over gloo, so no shared file system is needed), which writes the one JSON
and predictions file a single-process run writes. Without ``WORLD_SIZE`` (or with 1) nothing of
this is used.
"""
from __future__ import annotations

import datetime
import os
from dataclasses import dataclass
from typing import Any, Optional


@dataclass(frozen=True)
class World:
    """This process's place in the run: ``rank`` of ``size`` processes, ``local_rank`` on its machine."""

    rank: int = 0
    size: int = 1
    local_rank: int = 0

    @property
    def distributed(self) -> bool:
        return self.size > 1


def world_from_env(env: Optional[dict] = None) -> World:
    """The :class:`World` that ``torchrun`` (or any launcher setting ``RANK``/``WORLD_SIZE``) describes."""
    env = os.environ if env is None else env
    size = int(env.get("WORLD_SIZE", "1") or 1)
    rank = int(env.get("RANK", "0") or 0)
    local = int(env.get("LOCAL_RANK", str(rank)) or 0)
    if size < 1 or not 0 <= rank < size:
        raise ValueError(f"RANK={rank} is not in [0, WORLD_SIZE={size})")
    return World(rank, size, local)


def device_for(device: str, world: World) -> str:
    """``cuda`` becomes ``cuda:LOCAL_RANK`` when several processes share a machine; others stay."""
    if world.distributed and device == "cuda":
        return f"cuda:{world.local_rank}"
    return device


class Group:
    """The process group of a distributed run (gloo: works on CPU-only and GPU machines alike).

    Joins with ``env://`` (``MASTER_ADDR``, ``MASTER_PORT`` as torchrun sets them) unless a group
    exists already; leaves it on :meth:`close` only if it joined it. The timeout is long because
    shards finish at different times (a shard resumed nearly done waits for the others);
    ``torchrun`` stops the other processes when one fails, so a dead peer does not hang the run.
    """

    def __init__(self, world: World, timeout: datetime.timedelta = datetime.timedelta(days=7)):
        import torch.distributed as dist

        self.world = world
        self._dist = dist
        self._owned = False
        if world.distributed and not dist.is_initialized():
            if not dist.is_available():
                raise RuntimeError("WORLD_SIZE > 1 but torch.distributed is not available in this torch build")
            dist.init_process_group("gloo", rank=world.rank, world_size=world.size, timeout=timeout)
            self._owned = True

    def gather(self, obj: Any) -> Optional[list]:
        """Every rank's ``obj`` (picklable), in rank order, on rank 0; None on the others."""
        if not self.world.distributed:
            return [obj]
        out = [None] * self.world.size if self.world.rank == 0 else None
        self._dist.gather_object(obj, out, dst=0)
        return out

    def broadcast(self, obj: Any) -> Any:
        """Rank 0's ``obj`` on every rank."""
        if not self.world.distributed:
            return obj
        box = [obj if self.world.rank == 0 else None]
        self._dist.broadcast_object_list(box, src=0)
        return box[0]

    def barrier(self) -> None:
        if self.world.distributed:
            self._dist.barrier()

    def close(self) -> None:
        if self._owned and self._dist.is_initialized():
            self._dist.destroy_process_group()
            self._owned = False

    def __enter__(self) -> "Group":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

"""Runs over several processes (``torchrun``): this process's place, its device, the process group.

One home for what training (``doduo train run`` under ``torchrun``: NCCL on GPUs, gloo on CPU) and
sharded evaluation (``torchrun ... -m doduo eval tapvid``: gloo object collectives, so no shared
file system is needed) both need. With one process (no ``WORLD_SIZE``, or 1) every function here
is a no-op.
"""
from __future__ import annotations

import datetime
import os
from dataclasses import dataclass
from typing import Any, Optional

import torch
import torch.distributed as dist


@dataclass(frozen=True)
class World:
    """This process's place in the run: ``rank`` of ``size`` processes, ``local_rank`` on its machine."""

    rank: int = 0
    size: int = 1
    local_rank: int = 0

    @property
    def distributed(self) -> bool:
        return self.size > 1

    @property
    def is_main(self) -> bool:
        return self.rank == 0


@dataclass(frozen=True)
class DistInfo(World):
    """A :class:`World` with the torch device this process trains on."""

    device: torch.device = torch.device("cpu")


def world_from_env(env: Optional[dict] = None) -> World:
    """The :class:`World` that ``torchrun`` (or any launcher setting ``RANK``/``WORLD_SIZE``) describes."""
    env = os.environ if env is None else env
    size = int(env.get("WORLD_SIZE", "1") or 1)
    rank = int(env.get("RANK", "0") or 0)
    local = int(env.get("LOCAL_RANK", str(rank)) or 0)
    if size < 1 or not 0 <= rank < size:
        raise ValueError(f"RANK={rank} is not in [0, WORLD_SIZE={size}); launch with torchrun or fix the environment")
    return World(rank, size, local)


def device_for(device: str, world: World) -> str:
    """``cuda`` becomes ``cuda:LOCAL_RANK`` when several processes share a machine; others stay."""
    if world.distributed and device == "cuda":
        return f"cuda:{world.local_rank}"
    return device


def resolve_device(name: str, local_rank: int = 0) -> torch.device:
    """``auto`` -> this process's CUDA device if available, else CPU; ``cuda`` -> ``cuda:local_rank``."""
    if name == "auto":
        return torch.device(f"cuda:{local_rank}") if torch.cuda.is_available() else torch.device("cpu")
    from .checks import check_device

    dev = check_device(name)  # a one-line ValueError for a device this build or machine lacks
    if dev.type == "cuda" and dev.index is None:
        dev = torch.device(f"cuda:{local_rank}")
    return dev


def join_group(world: World, backend: str, timeout: Optional[datetime.timedelta] = None) -> bool:
    """Join the default process group (``env://``: ``MASTER_ADDR``/``MASTER_PORT`` as torchrun sets them).

    Nothing happens for one process or when a group exists already; True when this call made it.
    """
    if not world.distributed or dist.is_initialized():
        return False
    if not dist.is_available():
        raise RuntimeError("WORLD_SIZE > 1 but torch.distributed is not available in this torch build; run one process")
    kwargs = {} if timeout is None else {"timeout": timeout}
    dist.init_process_group(backend, rank=world.rank, world_size=world.size, **kwargs)
    return True


def init_distributed(device: str = "auto") -> DistInfo:
    """Training: join the process group when launched by ``torchrun`` (NCCL on CUDA, gloo otherwise)."""
    world = world_from_env()
    dev = resolve_device(device, world.local_rank)
    if world.distributed and not dist.is_initialized() and dev.type == "cuda":
        torch.cuda.set_device(dev)
    join_group(world, "nccl" if dev.type == "cuda" else "gloo")
    return DistInfo(world.rank, world.size, world.local_rank, dev)


def barrier(world: World) -> None:
    """Synchronize all ranks (no-op for one process)."""
    if world.distributed:
        dist.barrier()


def all_reduce_mean(value: torch.Tensor, world: World) -> torch.Tensor:
    """Mean of a tensor over ranks (for logging)."""
    if world.distributed:
        value = value.clone()
        dist.all_reduce(value)
        value /= world.size
    return value


def any_rank(flag: bool, info: DistInfo) -> bool:
    """Whether ``flag`` holds on any rank: the same answer on every rank (a MAX all-reduce on its device)."""
    value = torch.tensor(1.0 if flag else 0.0, device=info.device)
    if info.distributed:
        dist.all_reduce(value, op=dist.ReduceOp.MAX)
    return bool(value.item() > 0)


def cleanup(world: World) -> None:
    """Leave the process group."""
    if world.distributed and dist.is_initialized():
        dist.destroy_process_group()


class Group:
    """Object collectives on rank 0 over gloo (works on CPU-only and GPU machines alike).

    Joins the group unless one exists already and leaves it on :meth:`close` only if it joined it.
    The default timeout is long because shards finish at different times (a shard resumed nearly
    done waits for the others); ``torchrun`` stops the other processes when one fails, so a dead
    peer does not hang the run.
    """

    def __init__(self, world: World, timeout: datetime.timedelta = datetime.timedelta(days=7)):
        self.world = world
        self._owned = join_group(world, "gloo", timeout)

    def gather(self, obj: Any) -> Optional[list]:
        """Every rank's ``obj`` (picklable), in rank order, on rank 0; None on the others."""
        if not self.world.distributed:
            return [obj]
        out = [None] * self.world.size if self.world.is_main else None
        dist.gather_object(obj, out, dst=0)
        return out

    def barrier(self) -> None:
        """Synchronize all ranks (no-op for one process)."""
        barrier(self.world)

    def close(self) -> None:
        """Leave the process group if this group joined it."""
        if self._owned:
            cleanup(self.world)
            self._owned = False

    def __enter__(self) -> "Group":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

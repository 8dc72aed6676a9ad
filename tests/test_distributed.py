"""doduo.distributed with one process: what training and sharded evaluation see without torchrun.

Two real processes are run by tests/test_train_runs.py (DDP training) and tests/test_tapvid_protocol.py
(sharded TAP-Vid evaluation).
"""
from __future__ import annotations

import torch

from doduo.distributed import DistInfo, Group, World, any_rank, init_distributed, resolve_device, world_from_env


def test_local_rank_defaults_to_the_rank():
    assert world_from_env({"RANK": "2", "WORLD_SIZE": "3"}) == World(2, 3, 2)
    assert world_from_env({"WORLD_SIZE": ""}) == World(0, 1, 0)


def test_one_process_joins_no_group(monkeypatch):
    for name in ("RANK", "WORLD_SIZE", "LOCAL_RANK"):
        monkeypatch.delenv(name, raising=False)
    info = init_distributed("cpu")
    assert isinstance(info, World) and info == DistInfo(0, 1, 0, torch.device("cpu"))
    assert info.is_main and not info.distributed and not torch.distributed.is_initialized()
    assert any_rank(True, info) and not any_rank(False, info)


def test_group_of_one_gathers_its_own_object():
    with Group(World()) as group:
        assert group.gather({"a": 1}) == [{"a": 1}]
        group.barrier()
    assert not torch.distributed.is_initialized()


def test_resolve_device_uses_the_local_rank():
    assert resolve_device("cpu", 3) == torch.device("cpu")
    want = torch.device("cuda:0") if torch.cuda.is_available() else torch.device("cpu")
    assert resolve_device("auto", 0) == want

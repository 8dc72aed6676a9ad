"""Shared fixtures: recipe weights for the official network layout, reference outputs, loaded models, --runslow.

Test stand-ins (fake backbones, fixed-flow models, image pairs with a known shift) live in
tests/fakes.py, the one place for them.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

DATA = Path(__file__).parent / "data"


def pytest_addoption(parser):
    parser.addoption("--runslow", action="store_true", default=False, help="run tests marked slow")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--runslow"):
        return
    skip = pytest.mark.skip(reason="slow: run with --runslow")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)


def recipe_state_dict(seed: int = 0) -> dict[str, torch.Tensor]:
    """The reference weight recipe (see tests/data/README.md), re-implemented."""
    manifest = json.loads((DATA / "official_state_dict_manifest.json").read_text())["tensors"]
    g = torch.Generator().manual_seed(seed)
    sd = {}
    for e in manifest:
        name, shape = e["name"], tuple(e["shape"])
        x = torch.randn(shape, generator=g, dtype=torch.float64)
        if name.endswith("bias"):
            t = 0.02 * x
        elif len(shape) == 1:
            t = 1.0 + 0.1 * x
        elif name.endswith(("pos_embed", "cls_token")):
            t = 0.02 * x
        else:
            t = x * math.sqrt(1.0 / math.prod(shape[1:]))
        sd[name] = t.to(torch.float32)
    return sd


@pytest.fixture(scope="session")
def recipe_sd() -> dict[str, torch.Tensor]:
    return recipe_state_dict(0)


@pytest.fixture(scope="session")
def reference() -> dict[str, np.ndarray]:
    with np.load(DATA / "official_reference_outputs.npz") as z:
        return {k: z[k] for k in z.files}


@pytest.fixture(scope="session")
def official_ckpt(tmp_path_factory, recipe_sd) -> Path:
    """An official-format checkpoint file holding the recipe weights."""
    path = tmp_path_factory.mktemp("ckpt") / "doduo_official_recipe.pth"
    torch.save({"cur_step": 0, "cur_epoch": 0, "state_dict": recipe_sd, "optimizer": {}, "scheduler": {}}, path)
    return path


@pytest.fixture(scope="session")
def loaded_model():
    """``loaded_model(name, **options)``: ``doduo.load(name, **options)`` once per session (read-only use: tests
    must not change it)."""
    import doduo

    cache: dict = {}

    def get(name: str, **options):
        key = (name, tuple(sorted(options.items())))
        if key not in cache:
            cache[key] = doduo.load(name, **options)
        return cache[key]

    return get


@pytest.fixture(scope="session")
def gl_backend() -> str:
    """The headless MuJoCo GL backend (``doduo.sim.select_backend``), or a skip that says why none works."""
    from doduo.sim import BackendError, select_backend

    try:
        return select_backend()
    except BackendError as exc:
        pytest.skip(f"MuJoCo cannot render headless here: {exc}")

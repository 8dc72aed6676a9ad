"""The built-in registry entries in one place, and the lookups that need them all.

Importing this module registers every built-in model (:mod:`doduo.pretrained`, :mod:`doduo.baselines`)
and backbone (:mod:`doduo.backbones.catalog`) in the registries of :mod:`doduo.registry`, which itself
imports no entry (the rule of torchvision's ``models`` / ``_api`` split). :func:`doduo.load` and the
command line look names up here.
"""
from __future__ import annotations

from typing import Optional

from .backbones.catalog import BACKBONES
from .baselines.opencv_flow import DISFlow, FarnebackFlow  # noqa: F401 - importing them registers the OpenCV baselines
from .baselines.simple import ZeroFlow  # noqa: F401 - registers the zero flow
from .pretrained import model_from_file  # noqa: F401 - registers the Doduo names
from .registry import DEFAULT_MODEL, MODELS, ModelSpec, Spec, UnknownNameError

__all__ = ["DEFAULT_MODEL", "MODELS", "UnknownNameError", "list_models", "get_spec", "specs", "build", "downloadable",
           "describe_weights"]


def list_models(pattern: Optional[str] = None) -> list[str]:
    """Names accepted by :func:`doduo.load`, sorted; ``pattern`` filters them (``fnmatch``, e.g. ``"dino*"``)."""
    return MODELS.names(pattern)


def get_spec(name: str) -> ModelSpec:
    """The :class:`~doduo.registry.ModelSpec` of a model name; :class:`UnknownNameError` naming the choices otherwise."""
    return MODELS.get(name)


def specs() -> list[ModelSpec]:
    """Every model spec, in :func:`list_models` order."""
    return list(MODELS)


def build(name: Optional[str] = None, device: str = "cpu", **options):
    """Instantiate a registered model by name (None: :data:`~doduo.registry.DEFAULT_MODEL`)."""
    return get_spec(name or DEFAULT_MODEL).build(device=device, **options)


def downloadable() -> dict[str, Spec]:
    """Models and backbones whose weights have an online source, by name (what ``doduo download`` takes)."""
    found = {s.name: s for s in (*MODELS, *BACKBONES) if s.weights.online}
    return dict(sorted(found.items()))


def describe_weights(spec: ModelSpec) -> str:
    """Where a model's weights come from, in one line, with its prior's own source."""
    text = spec.weights.describe(spec.name)
    if spec.prior is None:
        return text
    return f"{text} (+ {spec.prior} prior: {BACKBONES.get(spec.prior).describe_weights()})"

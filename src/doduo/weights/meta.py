"""The metadata schema of a Doduo weights file: versioned, validated, written and read here.

A ``.safetensors`` file written by :func:`doduo.weights.write_weights` carries
:meth:`WeightsMeta.to_dict` as JSON in its ``doduo_config`` metadata and in a sidecar ``.json``
(which also holds the training config). Files without metadata (the authors' checkpoints, bare
state dicts) get a :class:`WeightsMeta` inferred from their tensors (:func:`infer_prior`).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, Mapping, Optional

import torch

from ..models.matching import check_ratio
from ..models.network import STRIDE
from ..models.updater import UPDATER_PREFIX, check_updater
from ..models.upsampler import UPSAMPLER_PREFIX, check_upsampler

FORMAT = "doduo-net/1"  # the schema version this doduo writes
READ_FORMATS = (FORMAT,)  # the schema versions this doduo reads
INPUT_MULTIPLE = 16  # H and W of a Doduo network's input must be multiples of this


class WeightsError(ValueError):
    """A weights file that cannot be read, whose metadata is invalid, or that does not fit the network."""


def _is_int(value: object) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


@dataclass(frozen=True)
class WeightsMeta:
    """What a Doduo weights file states about itself.

    Attributes:
        format: schema version (one of :data:`READ_FORMATS`).
        prior: backbone name of the frozen semantic prior (``doduo.backbones.list_backbones()``);
            None = no prior.
        candidate_ratio: share of target cells kept as candidates per source cell, in (0, 1].
        upsampler: ``"bilinear"`` or ``"convex"`` (learned, tensors under ``upsampler.``).
        updater: ``"none"`` or ``"local"`` (learned local update of the 1/8 flow, tensors under ``updater.``).
        stride: input pixels per flow-grid cell.
        input_multiple: the network's H and W must be multiples of this.
        trained_steps: optimizer steps of the run that wrote the file (None: not recorded).
        trained_steps_total: ``trained_steps`` plus those of the weights that run started from.
        init: the weights file that run started from (None: from scratch or not recorded).
        train_resolution: the training crop ``(H, W)``.
        extra: further free fields, kept and written back, not interpreted.
    """

    format: str = FORMAT
    prior: Optional[str] = "dinov2_vits14"
    candidate_ratio: Optional[float] = 0.01
    upsampler: str = "bilinear"
    updater: str = "none"
    stride: int = STRIDE
    input_multiple: int = INPUT_MULTIPLE
    trained_steps: Optional[int] = None
    trained_steps_total: Optional[int] = None
    init: Optional[str] = None
    train_resolution: Optional[tuple[int, int]] = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        set_ = object.__setattr__  # frozen: normalise in place once, here
        if self.format not in READ_FORMATS:
            raise WeightsError(f"weights format {self.format!r} is not one this doduo reads ({', '.join(READ_FORMATS)}); "
                               "upgrade doduo (pip install -U doduo) to load these weights")
        if self.prior is not None and (not isinstance(self.prior, str) or not self.prior):
            raise WeightsError(f"prior must be a backbone name or null, got {self.prior!r}")
        set_(self, "prior", None if self.prior == "none" else self.prior)
        try:
            set_(self, "candidate_ratio", check_ratio(self.candidate_ratio, allow_none=True))
            check_upsampler(self.upsampler)
            check_updater(self.updater)
        except (TypeError, ValueError) as exc:
            raise WeightsError(str(exc)) from None
        for name in ("stride", "input_multiple"):
            value = getattr(self, name)
            if not _is_int(value) or value <= 0:
                raise WeightsError(f"{name} must be a positive integer, got {value!r}")
        for name in ("trained_steps", "trained_steps_total"):
            value = getattr(self, name)
            if value is not None and (not _is_int(value) or value < 0):
                raise WeightsError(f"{name} must be a non-negative integer or null, got {value!r}")
        if None not in (self.trained_steps, self.trained_steps_total) and self.trained_steps_total < self.trained_steps:
            raise WeightsError(f"trained_steps_total ({self.trained_steps_total}) is below trained_steps ({self.trained_steps})")
        if self.init is not None and not isinstance(self.init, str):
            raise WeightsError(f"init must be a file name or null, got {self.init!r}")
        if self.train_resolution is not None:
            res = self.train_resolution
            if isinstance(res, (str, bytes)) or not hasattr(res, "__len__") or len(res) != 2 or not all(
                    _is_int(v) and v > 0 for v in res):
                raise WeightsError(f"train_resolution must be [H, W] (positive integers) or null, got {res!r}")
            set_(self, "train_resolution", (int(res[0]), int(res[1])))
        if not isinstance(self.extra, Mapping) or not all(isinstance(k, str) for k in self.extra):
            raise WeightsError(f"extra must map names to values, got {self.extra!r}")
        clash = sorted(set(self.extra) & set(schema_fields()))
        if clash:
            raise WeightsError(f"extra fields {clash} shadow schema fields; set those fields instead")
        set_(self, "extra", dict(self.extra))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form written into a weights file: the schema fields in order, then ``extra``."""
        out = {name: getattr(self, name) for name in schema_fields()}
        if out["train_resolution"] is not None:
            out["train_resolution"] = list(out["train_resolution"])
        return {**out, **self.extra}

    @classmethod
    def from_dict(cls, config: Mapping[str, Any], sd: Mapping[str, torch.Tensor], source: object = "weights") -> "WeightsMeta":
        """Validate a file's metadata; absent fields are inferred from ``sd`` (prior, upsampler, updater) or defaulted.

        Metadata without ``format`` (hand-written sidecars) is read as the current format.

        Raises:
            WeightsError: one line naming ``source``, the field and what is accepted.
        """
        known = schema_fields()
        values = {k: config[k] for k in known if k in config}
        values.setdefault("prior", infer_prior(sd, config))
        values.setdefault("upsampler", "convex" if any(k.startswith(UPSAMPLER_PREFIX) for k in sd) else "bilinear")
        values.setdefault("updater", "local" if any(k.startswith(UPDATER_PREFIX) for k in sd) else "none")
        try:
            return cls(**values, extra={k: v for k, v in config.items() if k not in known})
        except WeightsError as exc:
            raise WeightsError(f"{source}: {exc}") from None

    def total_steps(self) -> int:
        """Training steps in these weights: ``trained_steps_total``, else ``trained_steps``, else 0."""
        if self.trained_steps_total is not None:
            return self.trained_steps_total
        return self.trained_steps or 0

    def replace(self, **changes: Any) -> "WeightsMeta":
        """A copy with ``changes`` applied (validated again)."""
        return dataclasses.replace(self, **changes)


def schema_fields() -> tuple[str, ...]:
    """The named fields of :class:`WeightsMeta`, in file order (``extra`` excluded)."""
    return tuple(f.name for f in dataclasses.fields(WeightsMeta) if f.name != "extra")


def infer_prior(sd: Mapping[str, torch.Tensor], config: Mapping) -> Optional[str]:
    """Which semantic prior a state dict needs: from the config, else from its ``dino.*`` tensors."""
    if "prior" in config:
        return config["prior"]
    w = sd.get("dino.patch_embed.proj.weight")
    if w is None:
        return "dinov2_vits14"
    return {8: "dino_vits8", 14: "dinov2_vits14"}.get(int(w.shape[-1]), "dino_vits8")

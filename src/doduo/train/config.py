"""Training configuration: nested dataclasses <-> YAML, with ``key.sub=value`` command-line overrides.

>>> cfg = load_config("configs/default.yaml", ["optim.steps=100", "data.batch_size=2"])
>>> cfg.optim.steps
100

A file may start from another with ``base: other.yaml`` (the ablation configs do). Unknown keys
are errors (no silent typos). The resolved configuration is written next to every run
(``config.yaml``) so a run can be reproduced or resumed exactly.
"""
from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Sequence, Union, get_args, get_origin, get_type_hints

import yaml

from .synthetic import MotionRanges


@dataclass
class DataConfig:
    """Where frame pairs come from and how they are cropped."""

    videos: list[str] = field(default_factory=list)  # video files, or folders searched for videos
    frame_dirs: list[str] = field(default_factory=list)  # YouTube-VOS roots (JPEGImages/<video>/) or frame folders
    interval_seconds: Optional[list[float]] = field(default_factory=lambda: [1.0, 3.0])
    interval_frames: Optional[list[int]] = None  # e.g. [5, 15], the authors' preset; overrides seconds
    both_directions: bool = True  # target before or after the source
    frame_rate: float = 24.0  # assumed for frame folders (videos carry their own)
    frame_stride: int = 1  # only every n-th frame is used (as source and as target)
    max_frames_per_clip: int = 0  # 0 = all
    base_size: list[int] = field(default_factory=lambda: [320, 320])  # resize (H, W) per frame
    crop_size: list[int] = field(default_factory=lambda: [256, 256])  # random crop (H, W) per frame
    crops_per_frame: int = 0  # 0 = fresh random crop each time; n > 0 = n fixed crops per frame (cacheable)
    segments: str = "auto"  # auto (png if seg_dir else kmeans) | png | kmeans | quadrants
    seg_dir: Optional[str] = None  # parallel tree <seg_dir>/<video>/<frame>.png of instance ids
    max_segments: int = 32  # one-hot channels; ids >= max_segments are dropped
    kmeans_clusters: int = 6
    min_segment_area: float = 0.0  # segments smaller than this share of the crop are dropped before top-k
    cache_dir: Optional[str] = None  # frozen semantic features + built-in segments cache
    batch_size: int = 4
    num_workers: int = 0


@dataclass
class SyntheticConfig:
    """Synthetic motion with exact flow, rendered from unlabeled photos / video frames (doduo.train.synthetic)."""

    ratio: float = 0.0  # share of optimizer steps whose batch is synthetic (0 = the paper's recipe only)
    photo_dirs: list[str] = field(default_factory=list)  # unlabeled photo folders (searched recursively)
    exclude: list[str] = field(default_factory=list)  # path substrings never used (evaluation data)
    video_backgrounds: float = 0.3  # share of backgrounds taken from the training clips' frames
    holdout_every: int = 10  # every n-th photo (sorted by path) is held out for validation; 0 = none
    # the motion ranges (defaults: the renderer's own, doduo.train.synthetic.MotionRanges)
    max_shift: float = MotionRanges.max_shift  # background translation, share of the crop side
    max_rotation: float = MotionRanges.max_rotation  # in-plane rotation of the whole frame, degrees either way
    scale: list[float] = field(default_factory=lambda: list(MotionRanges.scale))  # zoom of the whole frame, [low, high]
    perspective: float = MotionRanges.perspective  # corner jitter of the whole frame, share of the crop side
    max_layers: int = MotionRanges.max_layers  # independently moving foreground layers
    layer_rotation: float = MotionRanges.layer_rotation  # rotation of each layer, degrees either way
    nonrigid: float = MotionRanges.nonrigid  # smooth deformation amplitude, share of the crop side
    small_motion: float = 0.2  # share of pairs whose motion ranges are shrunk to <= 20 % (precision near zero)
    ordinary_motion: float = 0.0  # share of pairs whose frame and layer rotation, scale and perspective are MotionRanges' defaults
    small_layers: float = 0.0  # share of pairs whose layers are small objects moving far (doduo.train.synthetic_data.small_layers)
    photometric: bool = MotionRanges.photometric  # lighting / colour / blur / noise changes


@dataclass
class ModelConfig:
    """The network trained."""

    backbone: str = "dinov2_vits14"  # frozen semantic features (prior and feature-metric loss)
    semantic_prior: bool = True  # False = the "w/o semantic prior" ablation (no candidate mask)
    candidate_ratio: float = 0.01
    init: Optional[str] = None  # optional .safetensors / checkpoint to start from
    upsampler: str = "bilinear"  # bilinear (the paper's network) | convex (learned, beyond the paper; doduo.models.upsampler)
    updater: str = "none"  # none (the paper's network) | local (learned local update, beyond the paper; doduo.models.updater)
    train_only: list[str] = field(default_factory=list)  # name prefixes of the trained tensors, e.g. [updater.]; empty: all
    prior_bf16: bool = False  # run the frozen prior under bf16 autocast when its tokens are not cached (~3x faster on CPU)


@dataclass
class LossConfig:
    """Loss weights and the visible-region mode (Table 2 switches)."""

    photometric: float = 1.0
    featuremetric: float = 1.0
    distance: float = 1.0
    smoothness: float = 0.0
    visible: str = "topk"  # topk | topk+motion (moving pixels as one more region, beyond the paper) | none | cycle
    top_k: int = 2
    legacy_warp: bool = True  # the official 2x/(W-1)-1 warp normalization
    flow: float = 1.0  # supervised robust end-point error on synthetic batches (full-resolution + 1/8 flow)
    distill: float = 0.0  # the same loss on real video batches, towards a frozen teacher's consistent flow (doduo.train.distill)
    teacher: Optional[str] = None  # the teacher's weights file (refined by DIS at the default's size); None = model.init
    distill_round_trip: float = 2.0  # a teacher pixel is a label when its forward-backward round trip misses by <= this (px)
    surface_balance: float = 0.0  # synthetic flow loss: 0 = mean over pixels, 1 = each surface an equal share (losses.surface_weights)


@dataclass
class OptimConfig:
    """AdamW + linear warm-up + cosine."""

    steps: int = 1000
    lr: float = 2e-4
    betas: list[float] = field(default_factory=lambda: [0.9, 0.95])
    weight_decay: float = 0.05
    warmup_steps: int = 100
    cosine_steps: int = 0  # cosine period; 0 = decay to min_lr exactly at `steps`
    min_lr: float = 0.0
    grad_clip: float = 1.0  # max global grad norm; 0 = off


@dataclass
class TrainConfig:
    """Everything a run needs."""

    data: DataConfig = field(default_factory=DataConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    synthetic: SyntheticConfig = field(default_factory=SyntheticConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    out_dir: str = "runs/default"
    seed: int = 12345
    device: str = "auto"  # auto | cpu | cuda | cuda:N
    amp: str = "auto"  # auto (bf16 on CPU, fp16 on CUDA) | none | bf16 | fp16
    threads: int = 0  # torch CPU threads; 0 = torch default
    checkpoint_every: int = 100
    snapshot_every: int = 0  # also export weights to <out_dir>/snapshots/step_XXXXXX.safetensors every n steps (0 = off)
    log_every: int = 10
    progress: bool = True


def to_dict(cfg: Any) -> dict:
    """A plain nested dict of a config dataclass."""
    return dataclasses.asdict(cfg)


def _coerce(value: Any, hint: Any, key: str) -> Any:
    """Convert a YAML / CLI value to the annotated type; raises ValueError naming ``key``."""
    origin = get_origin(hint)
    if origin is Union:  # Optional[X]
        if value is None or (isinstance(value, str) and value.lower() in ("none", "null", "~")):
            return None
        hint = next(a for a in get_args(hint) if a is not type(None))
        origin = get_origin(hint)
    if origin is list:
        if isinstance(value, str):
            value = yaml.safe_load(value) if value.strip().startswith("[") else [v for v in value.split(",") if v]
        if not isinstance(value, (list, tuple)):
            value = [value]
        (item,) = get_args(hint) or (Any,)
        return [_coerce(v, item, key) for v in value]
    if hint is bool:
        if isinstance(value, str):
            if value.lower() in ("1", "true", "yes", "on"):
                return True
            if value.lower() in ("0", "false", "no", "off"):
                return False
            raise ValueError(f"{key}: expected true/false, got {value!r}")
        return bool(value)
    if hint in (int, float, str):
        try:
            return hint(value)
        except (TypeError, ValueError):
            raise ValueError(f"{key}: expected {hint.__name__}, got {value!r}") from None
    return value


def from_dict(cls: type, data: dict, prefix: str = "") -> Any:
    """Build config dataclass ``cls`` from a nested dict; unknown keys raise ValueError."""
    hints = get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = set(data) - names
    if unknown:
        raise ValueError(f"unknown config key(s) {sorted(prefix + k for k in unknown)}; valid: {sorted(names)}")
    kwargs = {}
    for name, value in data.items():
        hint = hints[name]
        if dataclasses.is_dataclass(hint):
            if not isinstance(value, dict):
                raise ValueError(f"{prefix}{name}: expected a mapping")
            kwargs[name] = from_dict(hint, value, f"{prefix}{name}.")
        else:
            kwargs[name] = _coerce(value, hint, prefix + name)
    return cls(**kwargs)


def apply_overrides(data: dict, overrides: Sequence[str]) -> dict:
    """Apply ``a.b=value`` strings (values parsed as YAML scalars) to a nested dict, in place."""
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"override {item!r} is not key=value (e.g. optim.steps=100)")
        key, raw = item.split("=", 1)
        parts = key.strip().split(".")
        node = data
        for p in parts[:-1]:
            if not isinstance(node, dict):
                break
            node = node.setdefault(p, {})
        if not isinstance(node, dict) or not all(parts):
            raise ValueError(f"override {key!r}: {'.'.join(parts[:-1])!r} is not a config section")
        try:
            value = yaml.safe_load(raw) if raw.strip() else ""
        except yaml.YAMLError as exc:
            raise ValueError(f"override {item!r}: the value is not valid YAML ({str(exc).splitlines()[0]})") from None
        node[parts[-1]] = raw if isinstance(value, (dict,)) else value
    return data


def load_config(path: Optional[Union[str, os.PathLike]] = None, overrides: Sequence[str] = ()) -> TrainConfig:
    """Read a YAML config (or the defaults when ``path`` is None) and apply overrides."""
    base = to_dict(TrainConfig())
    if path is not None:
        _merge(base, read_yaml(Path(path)))
    apply_overrides(base, overrides)
    return validate(from_dict(TrainConfig, base))


# settings that must be at least this (integers); checked when a config is read
MINIMUMS = {"optim.steps": 1, "checkpoint_every": 1, "log_every": 1, "snapshot_every": 0, "data.batch_size": 1,
            "data.num_workers": 0, "data.max_segments": 1, "data.kmeans_clusters": 1, "data.frame_stride": 1,
            "data.max_frames_per_clip": 0, "data.crops_per_frame": 0, "optim.warmup_steps": 0, "optim.cosine_steps": 0,
            "loss.top_k": 1, "threads": 0, "synthetic.holdout_every": 0, "synthetic.max_layers": 0}


def validate(cfg: TrainConfig) -> TrainConfig:
    """Raise a ValueError naming the first setting out of range (e.g. ``checkpoint_every: 0``); returns ``cfg``."""
    for key, low in MINIMUMS.items():
        node: Any = cfg
        for part in key.split("."):
            node = getattr(node, part)
        if node < low:
            raise ValueError(f"{key} must be >= {low}, got {node}")
    if cfg.loss.distill < 0:
        raise ValueError(f"loss.distill must be >= 0, got {cfg.loss.distill}")
    if cfg.loss.distill > 0 and not (cfg.loss.teacher or cfg.model.init):
        raise ValueError("loss.distill needs a teacher: set loss.teacher (a weights file) or model.init")
    if not 0.0 <= cfg.loss.surface_balance <= 1.0:
        raise ValueError(f"loss.surface_balance must be in [0, 1] (0: mean over pixels), got {cfg.loss.surface_balance}")
    if not cfg.loss.distill_round_trip > 0:
        raise ValueError(f"loss.distill_round_trip must be > 0 pixels, got {cfg.loss.distill_round_trip}")
    r = cfg.model.candidate_ratio
    if not 0.0 < r <= 1.0:
        raise ValueError(f"model.candidate_ratio must be in (0, 1] (share of target cells kept, e.g. 0.01), got {r}")
    from ..models.upsampler import check_upsampler

    check_upsampler(cfg.model.upsampler)
    from ..models.updater import check_updater

    check_updater(cfg.model.updater)
    if not 0.0 <= cfg.synthetic.ratio <= 1.0:
        raise ValueError(f"synthetic.ratio must be in [0, 1], got {cfg.synthetic.ratio}")
    syn = cfg.synthetic
    if len(syn.scale) != 2 or not 0.0 < syn.scale[0] <= syn.scale[1]:
        raise ValueError(f"synthetic.scale must be [low, high] with 0 < low <= high (e.g. [0.5, 2.0]), got {syn.scale}")
    for key in ("small_motion", "ordinary_motion", "small_layers"):
        if not 0.0 <= getattr(syn, key) <= 1.0:
            raise ValueError(f"synthetic.{key} must be a share in [0, 1], got {getattr(syn, key)}")
    for key in ("max_rotation", "layer_rotation"):
        if not 0.0 <= getattr(syn, key) <= 180.0:
            raise ValueError(f"synthetic.{key} must be in [0, 180] degrees, got {getattr(syn, key)}")
    if not cfg.optim.lr > 0:
        raise ValueError(f"optim.lr must be > 0, got {cfg.optim.lr}")
    for key in ("base_size", "crop_size"):
        size = getattr(cfg.data, key)
        if len(size) != 2 or min(size) < 16:
            raise ValueError(f"data.{key} must be [H, W] with sides >= 16, got {size}")
    return cfg


def read_yaml(path: Path, _seen: tuple = ()) -> dict:
    """A config file as a dict; a top-level ``base: other.yaml`` (relative to the file) is read first
    and this file's keys are merged over it."""
    if not path.is_file():
        raise FileNotFoundError(f"config file {path} not found")
    if path.resolve() in _seen:
        raise ValueError(f"config {path}: circular 'base'")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as exc:
        raise ValueError(f"{path} is not valid YAML: {' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        raise ValueError(f"{path}: top level must be a mapping")
    parent = data.pop("base", None)
    if parent is None:
        return data
    merged = read_yaml((path.parent / parent), _seen + (path.resolve(),))
    _merge(merged, data)
    return merged


def _merge(base: dict, new: dict) -> None:
    for k, v in new.items():
        if isinstance(v, dict) and isinstance(base.get(k), dict):
            _merge(base[k], v)
        else:
            base[k] = v


def save_config(cfg: TrainConfig, path: Union[str, os.PathLike]) -> None:
    """Write the resolved configuration as YAML."""
    Path(path).write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))

"""Builders behind the registry names (see :mod:`doduo.registry`)."""
from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path
from typing import Optional

from .atomic import atomic_write
from .backbones import MissingWeightsError, build_backbone, cache_dir
from .checkpoint import CheckpointError, PathLike, infer_prior, load_into, read_weights
from .model import DoduoModel
from .models.doduo_net import DoduoNet
from .models.semantic_flow import SemanticFlowNet

DEFAULT_WEIGHTS = "doduo_dinov2s14.safetensors"
OFFICIAL_CACHE_NAMES = ("doduo-official.pth", "doduo-official.ckpt", "doduo-official.safetensors", "doduo-official.bin")
HUB_REPO = "stevetod/doduo"


def model_from_file(path: PathLike, device: str = "cpu", name: Optional[str] = None, prior_weights: Optional[PathLike] = None,
                    **options) -> DoduoModel:
    """A :class:`DoduoModel` from any accepted weights file (see :mod:`doduo.checkpoint`)."""
    sd, config = read_weights(path)
    prior_name = infer_prior(sd, config)
    has_prior = any(k.startswith("dino.") for k in sd)
    prior = None
    if config.get("prior", prior_name) is not None and prior_name != "none":
        prior = build_backbone(prior_name, weights=prior_weights, pretrained=not has_prior)
    try:
        upsampler = config.get("upsampler", "convex" if any(k.startswith("upsampler.") for k in sd) else "bilinear")
        net = DoduoNet(prior, candidate_ratio=config.get("candidate_ratio", 0.01), upsampler=upsampler)
    except ValueError as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    load_into(net, sd, path, strict_prior=has_prior)
    if prior is not None:
        prior.requires_grad_(False)
    return DoduoModel(net, name=name or Path(path).stem, device=device, **options)


def bundled_weights() -> Path:
    """Path of the project's default weights shipped inside the package."""
    return Path(str(resources.files("doduo") / "weights" / DEFAULT_WEIGHTS))


def weights_file(name: str) -> Optional[Path]:
    """The weights file behind a model name: the bundled default for ``doduo``, a checkpoint path as
    given; None for other registry names (baselines, downloaded weights) or a missing file."""
    path = bundled_weights() if name == "doduo" else Path(name)
    return path if path.is_file() else None


def build_default(device: str = "cpu", **options) -> DoduoModel:
    """The project's own model (``doduo train``: real video + synthetic motion; DINOv2 ViT-S/14 prior, 10 % candidates)."""
    path = bundled_weights()
    if not path.is_file():
        raise FileNotFoundError(f"the default weights {path} are missing from this installation; reinstall doduo")
    return model_from_file(path, device=device, name="doduo", **options)


def find_official(cache: Optional[PathLike] = None) -> Optional[Path]:
    """The official checkpoint in the cache folder, if present."""
    root = cache_dir(cache)
    for n in OFFICIAL_CACHE_NAMES:
        if (root / n).is_file():
            return root / n
    return None


def download_official(cache: Optional[PathLike] = None) -> Path:
    """Fetch the authors' weights from the Hugging Face hub (explicit; needs network + huggingface_hub)."""
    try:
        from huggingface_hub import snapshot_download
    except ImportError as exc:
        raise RuntimeError("downloading needs huggingface_hub: pip install huggingface_hub") from exc
    folder = Path(snapshot_download(HUB_REPO, allow_patterns=["*.safetensors", "*.bin", "*.pth", "*.ckpt", "*.json"]))
    files = sorted(p for p in folder.rglob("*") if p.suffix in (".safetensors", ".bin", ".pth", ".ckpt"))
    if not files:
        raise RuntimeError(f"no weight file found in hf://{HUB_REPO} (looked for .safetensors/.bin/.pth/.ckpt)")
    dest = cache_dir(cache) / ("doduo-official" + (".safetensors" if files[0].suffix == ".safetensors" else ".pth"))
    with atomic_write(dest) as tmp:
        shutil.copyfile(files[0], tmp)
    return dest


def build_official(device: str = "cpu", path: Optional[PathLike] = None, download: bool = False, **options) -> DoduoModel:
    """The authors' released weights: a given file, the cache, or (only if ``download``) the hub."""
    path = Path(path) if path is not None else find_official()
    if path is None and download:
        path = download_official()
    if path is None:
        raise MissingWeightsError(
            f"doduo-official weights not found in {cache_dir()}: run `doduo download doduo-official` (online, needs "
            f"huggingface_hub) or pass the checkpoint file: doduo.load('/path/to/doduo.pth')"
        )
    return model_from_file(path, device=device, name="doduo-official", **options)


def build_semantic_baseline(device: str = "cpu", backbone: str = "dinov2_vits14", weights: Optional[PathLike] = None,
                            candidate_ratio: Optional[float] = 0.01, **options) -> DoduoModel:
    """The paper's DINO / DINOv2 soft-argmax baseline (no trainable weights)."""
    net = SemanticFlowNet(build_backbone(backbone, weights=weights), candidate_ratio=candidate_ratio)
    return DoduoModel(net, name=f"{backbone.split('_')[0]}-softargmax", device=device, **options)

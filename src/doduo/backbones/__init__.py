"""Frozen semantic backbones (DINO ViT-S/8, DINOv2 ViT-S/14) with a common dense-token interface.

See docs/backbones.md. Every backbone is a :class:`SemanticBackbone` with ``forward_grid(x, (h, w))
-> [B, h*w, C]`` on the 1/8 flow grid.
"""
from ..weights.sources import MissingWeightsError, cache_dir
from .backbone import SemanticBackbone
from .catalog import BACKBONES, BackboneSpec, build_backbone, download, get_backbone_spec, list_backbones
from .vit import DINO_VITS8, ViTConfig, VisionTransformer, build_dino_vits8

__all__ = [
    "SemanticBackbone", "MissingWeightsError", "cache_dir", "ViTConfig", "VisionTransformer", "DINO_VITS8",
    "build_dino_vits8", "BACKBONES", "BackboneSpec", "build_backbone", "download", "get_backbone_spec", "list_backbones",
]

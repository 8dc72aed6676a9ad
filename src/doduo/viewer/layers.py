"""Whole-image overlays of an inspected pair (flow colour, warped target, forward-backward map, confidence) and encoding.

All overlays live in the *source* frame, so the page can lay them over the source image.
"""
from __future__ import annotations

import base64
import io
from dataclasses import dataclass

import numpy as np
import torch
from matplotlib import colormaps
from PIL import Image

from ..conventions import round_trip_error, warp
from ..viz import flow_to_color
from .inspect import PairInspection


@dataclass
class Layers:
    """Overlay images [H, W, 3] uint8 and their scales.

    Attributes:
        flow: flow colour (Middlebury colour wheel: direction = colour, white = zero, full at ``flow_max`` px).
        warped: the target warped into the source frame with the forward flow (black = outside).
        fb: forward-backward error ``|f(p) + b(p + f(p))|``, magma colour map, white-hot at ``fb_max`` px.
        confidence: the model's confidence (docs/confidence.md), red 0 -> yellow -> green 1 (``RdYlGn``).
        flow_max, fb_max: the magnitudes of full colour, in pixels.
    """

    flow: np.ndarray
    warped: np.ndarray
    fb: np.ndarray
    confidence: np.ndarray
    flow_max: float
    fb_max: float


def fb_error_map(flow: np.ndarray, flow_bwd: np.ndarray) -> np.ndarray:
    """Forward-backward error [H, W] in pixels from flows [2, H, W] (``flow_bwd`` sampled at p + f(p))."""
    f = torch.from_numpy(np.ascontiguousarray(flow))[None]  # [1, 2, H, W]
    b = torch.from_numpy(np.ascontiguousarray(flow_bwd))[None]
    return round_trip_error(f, b)[0].numpy()


def make_layers(insp: PairInspection) -> Layers:
    """Compute the four overlays of an inspection."""
    mag = np.hypot(insp.flow[0], insp.flow[1])
    flow_max = max(float(np.percentile(mag, 99)), 1.0)
    dst = torch.from_numpy(insp.dst).permute(2, 0, 1)[None].float() / 255  # [1, 3, H, W]
    warped = warp(dst, torch.from_numpy(insp.flow)[None])[0].clamp(0, 1)  # [3, H, W]
    err = fb_error_map(insp.flow, insp.flow_bwd)
    fb_max = max(4.0, 2.0 * max(insp.stride))
    fb = colormaps["magma"](np.clip(err / fb_max, 0, 1))[..., :3]  # [H, W, 3] float
    return Layers(
        flow=flow_to_color(insp.flow, max_mag=flow_max),
        warped=(warped.permute(1, 2, 0).numpy() * 255).round().astype(np.uint8),
        fb=(fb * 255).round().astype(np.uint8),
        confidence=(colormaps["RdYlGn"](np.clip(insp.confidence, 0, 1))[..., :3] * 255).round().astype(np.uint8),
        flow_max=flow_max,
        fb_max=fb_max,
    )


def encode(image: np.ndarray, fmt: str = "png", quality: int = 90) -> bytes:
    """uint8 RGB [H, W, 3] -> PNG or JPEG bytes."""
    buf = io.BytesIO()
    im = Image.fromarray(image)
    if fmt == "png":
        im.save(buf, format="PNG", optimize=True)
    elif fmt == "jpeg":
        im.save(buf, format="JPEG", quality=quality)
    else:
        raise ValueError(f"unknown image format {fmt!r}; use 'png' or 'jpeg'")
    return buf.getvalue()


def data_url(data: bytes, fmt: str) -> str:
    """A ``data:`` URL for encoded image bytes."""
    return f"data:image/{fmt};base64," + base64.b64encode(data).decode("ascii")

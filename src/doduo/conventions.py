"""Coordinate conventions used everywhere in doduo (documented once, tested in tests/test_conventions.py).

* Points and flow vectors are **(x, y)**: x is the column, y the row. Flow tensors are
  ``[B, 2, H, W]`` with channel 0 = x displacement, channel 1 = y displacement, in pixels.
* ``target = source + flow``: the pixel at integer index (x, y) of the source image moves to
  (x + u, y + v) in the target image.
* **Pixel centres are integers.** Pixel (0, 0) covers [-0.5, 0.5] x [-0.5, 0.5]; an image of
  width W spans x in [-0.5, W - 0.5]. This is ``align_corners=False`` in PyTorch: a pixel
  coordinate x maps to the normalized coordinate ``(2x + 1) / W - 1``.
* A 1/8-resolution grid cell (i, j) has its centre at integer coordinates (j, i) *of the 1/8 grid*;
  flows at 1/8 are in 1/8-grid pixels and are multiplied by 8 when bilinearly upsampled
  (``align_corners=False``), as the official implementation does.
* The official training code warps with ``2x / (W - 1) - 1`` normalization under
  ``align_corners=False`` (a half-pixel mismatch); :func:`warp` offers it as ``legacy=True`` so the
  reference losses are reproduced, and uses the correct convention otherwise.
"""
from __future__ import annotations

from typing import Iterator, Optional

import numpy as np
import torch
import torch.nn.functional as F


def coords_grid(b: int, h: int, w: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """Pixel-centre coordinates of an h x w grid.

    Returns:
        ``[B, 2, h, w]`` tensor, channel 0 = x (column index), channel 1 = y (row index).
    """
    ys, xs = torch.meshgrid(
        torch.arange(h, device=device, dtype=dtype), torch.arange(w, device=device, dtype=dtype), indexing="ij"
    )
    return torch.stack([xs, ys], 0)[None].expand(b, 2, h, w)  # [B, 2, h, w]


def normalize_coords(points: torch.Tensor, h: int, w: int, legacy: bool = False) -> torch.Tensor:
    """Pixel coordinates (..., 2) as (x, y) -> ``grid_sample`` coordinates in [-1, 1].

    ``legacy=False`` matches ``align_corners=False`` exactly; ``legacy=True`` is the official
    code's ``2x / (W - 1) - 1``.
    """
    size = torch.tensor([w, h], dtype=points.dtype, device=points.device)
    if legacy:
        return 2.0 * points / (size - 1) - 1.0
    return (2.0 * points + 1.0) / size - 1.0


def sample(image: torch.Tensor, points: torch.Tensor, mode: str = "bilinear", legacy: bool = False,
           padding: str = "zeros") -> torch.Tensor:
    """Sample ``image`` [B, C, H, W] at pixel points [B, N, 2] (x, y) -> [B, N, C].

    ``padding`` is ``grid_sample``'s ``padding_mode`` ("zeros" or "border").
    """
    _, _, h, w = image.shape
    grid = normalize_coords(points, h, w, legacy)[:, :, None]  # [B, N, 1, 2]
    out = F.grid_sample(image, grid, mode=mode, padding_mode=padding, align_corners=False)  # [B, C, N, 1]
    return out[..., 0].transpose(1, 2)  # [B, N, C]


def warp(image: torch.Tensor, flow: torch.Tensor, legacy: bool = False, mode: str = "bilinear",
         rows: Optional[int] = None) -> torch.Tensor:
    """Backward-warp ``image`` [B, C, H, W] with ``flow`` [B, 2, H, W]: out(p) = image(p + flow(p)).

    ``rows`` bounds the working memory: the output is filled that many rows at a time (same values).
    """
    b, _, h, w = flow.shape
    if rows is not None and rows < h:
        out = image.new_empty((b, image.shape[1], h, w))
        for r, block in warp_blocks(image, flow, rows, legacy, mode):
            out[:, :, r:r + block.shape[2]] = block
        return out
    target = coords_grid(b, h, w, flow.device, flow.dtype) + flow  # [B, 2, H, W]
    grid = normalize_coords(target.permute(0, 2, 3, 1), h, w, legacy)  # [B, H, W, 2]
    return F.grid_sample(image, grid, mode=mode, padding_mode="zeros", align_corners=False)


def warp_blocks(image: torch.Tensor, flow: torch.Tensor, rows: int, legacy: bool = False,
                mode: str = "bilinear") -> Iterator[tuple[int, torch.Tensor]]:
    """:func:`warp` in blocks of ``rows`` rows: yields ``(first row, [B, C, rows, W] block)`` (same values)."""
    b, _, h, w = flow.shape
    for r in range(0, h, rows):
        base = coords_grid(1, min(rows, h - r), w, flow.device, flow.dtype) + flow.new_tensor([0.0, r]).view(1, 2, 1, 1)
        target = base + flow[:, :, r:r + rows]  # [B, 2, rows, W]: the rows' pixel centres, then the flow
        grid = normalize_coords(target.permute(0, 2, 3, 1), h, w, legacy)  # [B, rows, W, 2]
        yield r, F.grid_sample(image, grid, mode=mode, padding_mode="zeros", align_corners=False)


def upsample_flow(flow_cells: torch.Tensor, factor: int = 8) -> torch.Tensor:
    """Bilinear x``factor`` upsampling of a flow [B, 2, h, w] in grid cells -> [B, 2, h*f, w*f] in pixels."""
    h, w = flow_cells.shape[-2:]
    return F.interpolate(flow_cells, size=(h * factor, w * factor), mode="bilinear", align_corners=False) * factor


def low_to_full_coords(points_low: torch.Tensor, factor: int = 8) -> torch.Tensor:
    """Map coordinates on the 1/factor grid to full-resolution pixel coordinates (align_corners=False)."""
    return (points_low + 0.5) * factor - 0.5


def full_to_low_coords(points: torch.Tensor, factor: int = 8) -> torch.Tensor:
    """Inverse of :func:`low_to_full_coords`."""
    return (points + 0.5) / factor - 0.5


def outside_image(points, size):
    """True where (x, y) ``points [..., 2]`` (numpy or torch) lie outside an image of ``size = (H, W)``:
    pixel centres are at integers, so the image spans [-0.5, W - 0.5] x [-0.5, H - 0.5]."""
    h, w = size[0], size[1]
    x, y = points[..., 0], points[..., 1]
    return (x < -0.5) | (x > w - 0.5) | (y < -0.5) | (y > h - 0.5)


def round_trip_error(flow: torch.Tensor, backward: torch.Tensor) -> torch.Tensor:
    """|flow(p) + backward(p + flow(p))| [B, H, W] at every pixel centre p: how far the forward-backward round
    trip misses (pixels) for flows [B, 2, H, W] (``backward`` sampled bilinearly at the target, border-clamped)."""
    b, _, h, w = flow.shape
    f = flow.flatten(2).transpose(1, 2)  # [B, HW, 2]
    p = coords_grid(b, h, w, flow.device).flatten(2).transpose(1, 2)  # [B, HW, 2]
    return (f + sample(backward.to(f.dtype), p + f, padding="border")).norm(dim=-1).view(b, h, w)


def nearest_pixel(points: torch.Tensor, size) -> torch.Tensor:
    """The pixel centre nearest each (x, y) of ``points [..., 2]`` in an image of ``size = (H, W)``
    (rounded half to even as ``sample(..., mode="nearest")``, clamped into the image)."""
    h, w = size[0], size[1]
    return torch.stack([points[..., 0].round().clamp(0, w - 1), points[..., 1].round().clamp(0, h - 1)], -1)


def grid_points(height: int, width: int, n: int) -> np.ndarray:
    """An n x n grid of query points ``[n*n, 2]`` (x, y): the centres of an n x n tiling of the image
    (in pixel coordinates, pixel centres at integers; the one grid of the package)."""
    if n < 1:
        raise ValueError(f"grid size must be >= 1, got {n}")
    xs = (np.arange(n) + 0.5) * width / n - 0.5
    ys = (np.arange(n) + 0.5) * height / n - 0.5
    gx, gy = np.meshgrid(xs, ys)
    return np.stack([gx.ravel(), gy.ravel()], -1)

"""Shared pieces of the viewer tests (the image pair; the model is :func:`fakes.tiny_model`) and their own checks."""
from __future__ import annotations

import numpy as np
import torch

from fakes import shifted_pair, tiny_model

SHIFT = (16, 8)  # content moves by (+dx, +dy) pixels from source to target (whole 1/8 cells)


def image_pair(h: int = 250, w: int = 240) -> tuple[np.ndarray, np.ndarray]:
    """A real photograph crop and the same scene shifted by ``SHIFT`` (sizes not multiples of 16 by default)."""
    return shifted_pair(h, w, SHIFT)


def test_tiny_model_recovers_the_shift_in_the_interior():
    src, dst = image_pair(256, 256)
    p = torch.tensor([[128.0, 128.0], [100.0, 150.0], [160.0, 90.0]])
    m = tiny_model().match(src, dst, p)
    err = (m.points - p - torch.tensor(SHIFT, dtype=torch.float32)).norm(dim=1)
    assert float(err.median()) < 4.0, err


def test_image_pair_is_the_shifted_scene():
    src, dst = image_pair()
    dx, dy = SHIFT
    np.testing.assert_array_equal(src[: -dy, : -dx], dst[dy:, dx:])
    assert src.shape == (250, 240, 3)


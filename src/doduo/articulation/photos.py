"""Photo textures for the rendered articulation scenes: real photographs bundled with scikit-image
(no download, never a benchmark image), randomly cropped and tinted."""
from __future__ import annotations

from typing import Sequence

import cv2
import numpy as np
from skimage import data as skdata

# real photographs bundled with scikit-image (no download); grey ones get a random tint
PHOTOS = ("astronaut", "chelsea", "coffee", "rocket", "hubble_deep_field", "immunohistochemistry", "colorwheel")
GREY_PHOTOS = ("brick", "grass", "gravel", "camera", "moon", "coins")


def photo_texture(name: str, side: int = 192, tint: Sequence[float] = (1.0, 1.0, 1.0),
                  crop: Sequence[float] = (0.0, 0.0, 1.0, 1.0)) -> np.ndarray:
    """A scikit-image sample photograph as an anti-aliased uint8 texture ``[H', W', 3]``.

    Args:
        name: one of :data:`PHOTOS` or :data:`GREY_PHOTOS` (grey ones are replicated to RGB and
            multiplied by ``tint``).
        side: the longer side after resizing (area averaging pre-filters the texture so that it
            does not alias when minified).
        crop: (top, left, height, width) as fractions of the photo, taken before resizing.
    """
    if name not in PHOTOS + GREY_PHOTOS:
        raise ValueError(f"unknown photo {name!r}; choose one of {', '.join(PHOTOS + GREY_PHOTOS)}")
    img = np.asarray(getattr(skdata, name)())
    h, w = img.shape[:2]
    r0, c0 = int(crop[0] * h), int(crop[1] * w)
    img = img[r0 : r0 + max(2, int(crop[2] * h)), c0 : c0 + max(2, int(crop[3] * w))]
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=2) * np.asarray(tint, dtype=np.float64)
    img = np.clip(img[..., :3], 0, 255).astype(np.uint8)
    h, w = img.shape[:2]
    s = side / max(h, w)
    return cv2.resize(img, (max(2, round(w * s)), max(2, round(h * s))), interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)


def random_texture(rng: np.random.Generator, side: int = 192) -> np.ndarray:
    """A random photograph: a random crop (half to three quarters of each side) of a random bundled
    image, with a random tint for grey ones."""
    names = PHOTOS + GREY_PHOTOS
    name = names[rng.integers(len(names))]
    tint = rng.uniform(0.5, 1.0, 3) if name in GREY_PHOTOS else (1.0, 1.0, 1.0)
    ch, cw = rng.uniform(0.5, 0.75, 2)
    return photo_texture(name, side, tint, (rng.uniform(0, 1 - ch), rng.uniform(0, 1 - cw), ch, cw))

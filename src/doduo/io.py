"""Image input handling: paths, PIL images, uint8 arrays and float tensors -> [B, 3, H, W] float in [0, 1].

What is refused rather than guessed (see docs/inputs.md): decompression bombs (Pillow's
``Image.MAX_IMAGE_PIXELS`` guard), float values outside [0, 1] (e.g. a 0..255 float array),
integer arrays or tensors other than uint8, NaN / infinite values and sides below ``MIN_SIDE``.
16-bit files are scaled to the 8-bit range (not clipped), EXIF orientation is applied to files.
"""
from __future__ import annotations

import os
from pathlib import Path
from typing import Union

import cv2
import numpy as np
import torch
from PIL import Image, ImageOps, UnidentifiedImageError

ImageLike = Union[str, os.PathLike, Image.Image, np.ndarray, torch.Tensor]

IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
MIN_SIDE = 16
RANGE_TOLERANCE = 1e-3  # float inputs may exceed [0, 1] by this much (rounding); they are clamped
_SIXTEEN_BIT = ("I;16", "I;16B", "I;16L", "I;16N")
_RANGE_HINT = "float images must be in [0, 1]: divide 0..255 data by 255 (or pass uint8)"


class ImageInputError(ValueError):
    """Raised for inputs that cannot be turned into an RGB image batch."""


def read_image(path: Union[str, os.PathLike], upright: bool = True) -> np.ndarray:
    """Read an image file as uint8 RGB [H, W, 3], upright (EXIF orientation applied) by default.

    ``upright=False`` keeps the stored pixel layout (for an RGB frame that is pixel-aligned with a
    depth map, whose formats carry no orientation).

    Grayscale, palette and RGBA are converted; 16-bit grayscale is scaled to 8 bits (v / 257).
    A file whose header claims more pixels than Pillow's decompression-bomb guard allows
    (``2 * PIL.Image.MAX_IMAGE_PIXELS``) is refused before it is decoded.
    """
    path = Path(path)
    if not path.is_file():
        raise ImageInputError(f"image file not found: {path}")
    try:
        with Image.open(path) as im:
            if upright:
                ImageOps.exif_transpose(im, in_place=True)  # upright, without a copy of the pixels
            return pil_to_array(im, str(path))
    except Image.DecompressionBombError as exc:
        raise ImageInputError(f"{path}: {exc}; if the file is trusted, raise PIL.Image.MAX_IMAGE_PIXELS") from None
    except (UnidentifiedImageError, OSError, SyntaxError) as exc:
        raise ImageInputError(f"cannot decode image {path}: {exc}; pass a valid PNG/JPEG file") from exc


def pil_to_array(im: Image.Image, what: str = "PIL image") -> np.ndarray:
    """A PIL image -> uint8 RGB [H, W, 3] (16-bit scaled, mode F only if its values are in [0, 1])."""
    if im.mode in _SIXTEEN_BIT:
        a = np.asarray(im).astype(np.uint32)  # [H, W] 0..65535
        return np.repeat(((a + 128) // 257).astype(np.uint8)[..., None], 3, axis=2)
    if im.mode in ("I", "F"):  # 32-bit integer / float: the value range is not known from the mode
        a = np.array(im, dtype=np.float32)  # a writable copy [H, W]
        if im.mode == "I" and a.size and a.min() >= 0 and a.max() <= 65535:
            a = a / 65535.0
        _check_range(torch.from_numpy(a), what)
        return np.repeat(np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)[..., None], 3, axis=2)
    return np.asarray(im if im.mode == "RGB" else im.convert("RGB"))


def _check_range(t: torch.Tensor, what: str) -> None:
    if not torch.isfinite(t).all():
        raise ImageInputError(f"{what} contains NaN or infinite values")
    if t.numel() and (float(t.min()) < -RANGE_TOLERANCE or float(t.max()) > 1.0 + RANGE_TOLERANCE):
        raise ImageInputError(f"{what} has values in [{float(t.min()):g}, {float(t.max()):g}]; {_RANGE_HINT}")


def _array_to_rgb(a: np.ndarray) -> np.ndarray:
    if a.ndim == 2:
        a = a[..., None]
    if a.ndim != 3:
        raise ImageInputError(f"expected an image array [H, W(, C)], got shape {a.shape}")
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    elif a.shape[2] == 4:
        a = a[..., :3]
    elif a.shape[2] != 3:
        raise ImageInputError(f"expected 1, 3 or 4 channels, got {a.shape[2]} (shape {a.shape})")
    return a


def _int_hint(dtype) -> str:
    return (f"unsupported integer dtype {dtype}: pass uint8, or float in [0, 1] "
            "(divide 0..255 data by 255, 16-bit data by 65535)")


def to_batch(image: ImageLike) -> torch.Tensor:
    """Convert one image (or a batch tensor) to float32 RGB in [0, 1], shape [B, 3, H, W].

    Accepts a path, a PIL image, a uint8/float array [H, W(, C)] (uint8 is scaled by 1/255, float
    must be in [0, 1]), or a uint8/float tensor [3, H, W] / [B, 3, H, W] (float in [0, 1]).
    Grayscale is replicated to three channels, the alpha channel of RGBA is dropped. Other integer
    types, floats outside [0, 1] (beyond ``RANGE_TOLERANCE``, which is clamped) and non-finite
    values raise :class:`ImageInputError`.
    """
    if isinstance(image, (str, os.PathLike)):
        image = read_image(image)
    if isinstance(image, Image.Image):
        image = pil_to_array(image)
    if isinstance(image, np.ndarray):
        a = _array_to_rgb(image)
        if a.dtype == np.uint8:
            t = torch.from_numpy(a.astype(np.float32)).div_(255.0)  # [H, W, 3]: one float copy, in [0, 1]
        elif np.issubdtype(a.dtype, np.floating):
            t = torch.from_numpy(np.ascontiguousarray(a if a.flags.writeable else a.copy(), dtype=np.float32))
            t = _checked_range(t, "image")
        elif np.issubdtype(a.dtype, np.integer) or a.dtype == np.bool_:
            raise ImageInputError(_int_hint(a.dtype))
        else:
            raise ImageInputError(f"unsupported array dtype {a.dtype}; use uint8 or float in [0, 1]")
        t = t.permute(2, 0, 1)[None]  # [1, 3, H, W] (a view: the pixels stay channels-last in memory)
    elif isinstance(image, torch.Tensor):
        t = image.detach()
        if t.is_meta:
            raise ImageInputError("the image tensor is on the meta device (it has no values); pass a CPU or CUDA tensor")
        if t.ndim == 4 and t.shape[0] == 0:
            raise ImageInputError(f"the image batch is empty (shape {tuple(t.shape)}); pass at least one image")
        if t.dtype == torch.uint8:
            t = t.float() / 255.0
        elif not t.is_floating_point():
            raise ImageInputError(_int_hint(t.dtype))
        else:
            t = _checked_range(t, "image")
        if t.ndim == 3:
            t = t[None]
        if t.ndim != 4:
            raise ImageInputError(f"expected a tensor [3, H, W] or [B, 3, H, W], got shape {tuple(t.shape)}")
        if t.shape[1] == 1:
            t = t.expand(-1, 3, -1, -1)
        elif t.shape[1] == 4:
            t = t[:, :3]
        elif t.shape[1] != 3:
            raise ImageInputError(f"expected 1, 3 or 4 channels in dim 1, got shape {tuple(t.shape)}")
        t = t.float()
    else:
        raise ImageInputError(f"unsupported image type {type(image).__name__}; pass a path, PIL image, array or tensor")
    if t.shape[-1] < MIN_SIDE or t.shape[-2] < MIN_SIDE:
        raise ImageInputError(f"image of size {t.shape[-2]}x{t.shape[-1]} is too small (each side must be >= {MIN_SIDE})")
    return t


def _checked_range(t: torch.Tensor, what: str) -> torch.Tensor:
    """A float image ``t`` after :func:`_check_range`, clamped to [0, 1] when rounding left it just outside."""
    _check_range(t, what)
    if t.numel() and (float(t.min()) < 0.0 or float(t.max()) > 1.0):
        t = t.clamp(0.0, 1.0)
    return t


def to_pair(src: ImageLike, dst: ImageLike) -> tuple[torch.Tensor, torch.Tensor]:
    """Convert a source/target pair; both must have the same size and batch."""
    a, b = to_batch(src), to_batch(dst)
    if a.shape != b.shape:
        raise ImageInputError(
            f"source {tuple(a.shape)} and target {tuple(b.shape)} differ; resize both images to the same size"
        )
    return a, b


def normalize(image: torch.Tensor) -> torch.Tensor:
    """[B, 3, H, W] in [0, 1] -> ImageNet-normalized."""
    mean = torch.tensor(IMAGENET_MEAN, dtype=image.dtype, device=image.device).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD, dtype=image.dtype, device=image.device).view(1, 3, 1, 1)
    return (image - mean) / std


def write_flo(path: Union[str, os.PathLike], flow: np.ndarray) -> None:
    """Write a flow [2, H, W] or [H, W, 2] as a Middlebury ``.flo`` file."""
    if flow.ndim == 3 and flow.shape[0] == 2:
        flow = np.moveaxis(flow, 0, -1)
    h, w, _ = flow.shape
    rows = max(1, (1 << 20) // max(1, w))  # written in blocks of rows: no full-size copy
    with open(path, "wb") as f:
        np.array([202021.25], np.float32).tofile(f)
        np.array([w, h], np.int32).tofile(f)
        for r in range(0, h, rows):
            np.ascontiguousarray(flow[r:r + rows], dtype=np.float32).tofile(f)


def read_flo(path: Union[str, os.PathLike]) -> np.ndarray:
    """Read a Middlebury ``.flo`` file -> [H, W, 2] float32."""
    with open(path, "rb") as f:
        magic = np.fromfile(f, np.float32, 1)
        if magic.size != 1 or magic[0] != 202021.25:
            raise ValueError(f"{path} is not a .flo file (bad magic number)")
        w, h = np.fromfile(f, np.int32, 2)
        data = np.fromfile(f, np.float32, 2 * w * h)
    return data.reshape(h, w, 2)


def to_gray_u8(batch: torch.Tensor) -> list[np.ndarray]:
    """[B, 3, H, W] float in [0, 1] -> B grayscale uint8 [H, W] arrays (OpenCV's RGB -> grey weights)."""
    rgb = (batch.detach().clamp(0, 1) * 255.0).round().to(torch.uint8).permute(0, 2, 3, 1).cpu().numpy()  # [B, H, W, 3]
    return [cv2.cvtColor(np.ascontiguousarray(im), cv2.COLOR_RGB2GRAY) for im in rgb]

"""TAP-Vid datasets: pickle readers, the 256x256 convention and query sampling.

File format (the official TAP-Vid release): ``tapvid_davis.pkl`` is a dict ``video name -> {
'video': uint8 [T, H, W, 3], 'points': float [N, T, 2] normalized (x, y) in [0, 1], 'occluded':
bool [N, T]}``; the Kinetics and RGB-Stacking files hold the same per-video dicts in a list, and
Kinetics stores each frame JPEG-encoded (``bytes``). Both layouts are read here.

**Pixel-centre convention.** TAP-Vid's normalized point ``p`` times the frame size gives *raster*
coordinates, in which pixel ``i`` covers ``[i, i + 1)`` (its centre is at ``i + 0.5``). doduo puts
pixel centres at integers (:mod:`doduo.conventions`), so a raster point ``r`` is the doduo point
``r - 0.5``; :func:`raster_to_pixel` / :func:`pixel_to_raster` convert. The authors' evaluation
sampled queries half a pixel off this convention (a -0.5 px offset); doduo queries the model at
``r - 0.5`` and reports tracks back in raster coordinates, as the metric expects.

Pickles are Python object streams that can name any function to call. TAP-Vid is released only in
that format, so :func:`load_tapvid_pickle` reads it with :class:`RestrictedUnpickler`, which admits
only what the official files hold — numpy arrays and dtypes, builtin containers, numbers, strings
and bytes — and refuses every other global before it is imported or called: a crafted file cannot
run code.
"""
from __future__ import annotations

import io
import os
import pickle
from dataclasses import dataclass
from typing import Union

import numpy as np
from PIL import Image

PIXEL_CENTRE_OFFSET = 0.5  # raster coordinate of a pixel centre minus its doduo coordinate


@dataclass
class TapVidVideo:
    """One video prepared for evaluation at the evaluation raster (e.g. 256x256).

    Attributes:
        name: video name (dict key, or the list index as a string).
        video: uint8 ``[T, H, W, 3]`` frames at the evaluation resolution.
        query_points: ``[N, 3]`` float (t, y, x) in raster pixels.
        target_points: ``[N, T, 2]`` float (x, y) ground-truth tracks in raster pixels.
        occluded: ``[N, T]`` bool ground-truth occlusion.
    """

    name: str
    video: np.ndarray
    query_points: np.ndarray
    target_points: np.ndarray
    occluded: np.ndarray


def raster_to_pixel(points: np.ndarray) -> np.ndarray:
    """TAP-Vid raster (x, y) -> doduo pixel coordinates (centres at integers): ``r - 0.5``."""
    return np.asarray(points, dtype=np.float64) - PIXEL_CENTRE_OFFSET


def pixel_to_raster(points: np.ndarray) -> np.ndarray:
    """doduo pixel coordinates -> TAP-Vid raster coordinates: ``p + 0.5``."""
    return np.asarray(points, dtype=np.float64) + PIXEL_CENTRE_OFFSET


# (module, name) globals a TAP-Vid pickle may reference: numpy 1.x and 2.x array / scalar / dtype
# reconstruction, protocol-2 bytes, and builtin containers / numbers. Nothing else is imported.
ALLOWED_GLOBALS = frozenset({
    *((m, n) for m in ("numpy.core.multiarray", "numpy._core.multiarray") for n in ("_reconstruct", "scalar")),
    ("numpy.core.numeric", "_frombuffer"), ("numpy._core.numeric", "_frombuffer"),
    ("numpy", "ndarray"), ("numpy", "dtype"), ("_codecs", "encode"), ("collections", "OrderedDict"),
    *(("builtins", n) for n in ("set", "frozenset", "bytearray", "complex", "list", "dict", "tuple", "str", "bytes",
                                "int", "float", "bool")),
})


class RestrictedUnpickler(pickle.Unpickler):
    """``pickle.Unpickler`` that resolves only :data:`ALLOWED_GLOBALS`; any other global raises
    ``pickle.UnpicklingError`` before it is imported."""

    def find_class(self, module: str, name: str):
        if (module, name) not in ALLOWED_GLOBALS:
            raise pickle.UnpicklingError(f"refusing {module}.{name}: a TAP-Vid file holds only numpy arrays, "
                                         "numbers, strings, bytes and containers")
        return super().find_class(module, name)


def load_tapvid_pickle(path: Union[str, os.PathLike]) -> dict[str, dict]:
    """Read a TAP-Vid pickle into ``{name: {'video', 'points', 'occluded'}}`` (frames decoded).

    The file is read with :class:`RestrictedUnpickler`: a pickle that references anything but
    numpy arrays, dtypes, builtin containers, numbers, strings and bytes is refused, so no code in
    it runs.

    Raises:
        FileNotFoundError: when the file is missing.
        ValueError: when the file is not a readable pickle of that content, or not in the TAP-Vid layout.
    """
    if not os.path.isfile(path):
        raise FileNotFoundError(f"TAP-Vid file not found: {path}")
    try:
        with open(path, "rb") as f:
            data = RestrictedUnpickler(f).load()
    except (pickle.UnpicklingError, EOFError, AttributeError, ImportError, IndexError, TypeError, ValueError,
            KeyError, MemoryError) as exc:  # what a damaged or foreign pickle raises
        raise ValueError(f"{path}: not a readable TAP-Vid pickle ({type(exc).__name__}: {exc})") from None
    if isinstance(data, dict) and "video" in data and "points" in data:
        data = [data]
    if isinstance(data, (list, tuple)):
        data = {str(i): v for i, v in enumerate(data)}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a dict or list of TAP-Vid videos, got {type(data).__name__}")
    return {str(name): _check_entry(str(name), entry) for name, entry in data.items()}


def _decode_frames(name: str, frames) -> np.ndarray:
    if isinstance(frames, np.ndarray) and frames.dtype == np.uint8 and frames.ndim == 4:
        return frames
    try:
        decoded = [np.asarray(Image.open(io.BytesIO(f)).convert("RGB")) if isinstance(f, (bytes, bytearray)) else np.asarray(f)
                   for f in frames]
        if not decoded:
            raise ValueError("no frames")
        return np.stack(decoded).astype(np.uint8)
    except (OSError, ValueError, TypeError, Image.DecompressionBombError) as exc:
        raise ValueError(f"video {name!r}: cannot decode its frames ({exc})") from None


def _check_entry(name: str, entry) -> dict:
    if not isinstance(entry, dict) or not {"video", "points", "occluded"} <= set(entry):
        raise ValueError(f"video {name!r}: expected keys 'video', 'points', 'occluded'")
    video = _decode_frames(name, entry["video"])
    try:
        points = np.asarray(entry["points"], dtype=np.float64)
        occluded = np.asarray(entry["occluded"], dtype=bool)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"video {name!r}: points / occluded are not numeric arrays ({exc})") from None
    t = video.shape[0]
    if video.ndim != 4 or video.shape[-1] != 3:
        raise ValueError(f"video {name!r}: frames must be [T, H, W, 3], got {video.shape}")
    if points.ndim != 3 or points.shape[1:] != (t, 2) or occluded.shape != points.shape[:2]:
        raise ValueError(f"video {name!r}: points must be [N, {t}, 2] and occluded [N, {t}], got {points.shape}, {occluded.shape}")
    return {"video": video, "points": points, "occluded": occluded}


def resize_video(video: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """Resize uint8 frames ``[T, H, W, 3]`` to ``size = (H', W')`` (Lanczos, like the TAP-Vid tools)."""
    h, w = size
    if video.shape[1:3] == (h, w):
        return video
    return np.stack([np.asarray(Image.fromarray(f).resize((w, h), Image.LANCZOS)) for f in video])


def sample_queries_first(points: np.ndarray, occluded: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """'first' query mode: each track is queried at its first visible frame.

    Args:
        points: ``[N, T, 2]`` (x, y) raster tracks.
        occluded: ``[N, T]`` bool.

    Returns:
        ``(query_points [M, 3] (t, y, x), points [M, T, 2], occluded [M, T])`` for the M tracks
        that are visible at least once (never-visible tracks are dropped).
    """
    keep = (~occluded).any(axis=1)
    points, occluded = points[keep], occluded[keep]
    t = np.argmax(~occluded, axis=1)  # first visible frame, [M]
    idx = np.arange(points.shape[0])
    xy = points[idx, t]  # [M, 2]
    queries = np.stack([t.astype(np.float64), xy[:, 1], xy[:, 0]], axis=-1)
    return queries, points, occluded


def sample_queries_strided(points: np.ndarray, occluded: np.ndarray, stride: int = 5) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """'strided' query mode: every ``stride``-th frame queries each track visible in it.

    Tracks are repeated once per query frame, in frame order (as the official sampler does).

    Returns:
        ``(query_points [M, 3] (t, y, x), points [M, T, 2], occluded [M, T])``.
    """
    queries, tracks, occs = [], [], []
    for t in range(0, occluded.shape[1], stride):
        vis = ~occluded[:, t]
        q = np.stack([np.full(points.shape[0], float(t)), points[:, t, 1], points[:, t, 0]], axis=-1)
        queries.append(q[vis])
        tracks.append(points[vis])
        occs.append(occluded[vis])
    return np.concatenate(queries), np.concatenate(tracks), np.concatenate(occs)


def prepare_video(name: str, entry: dict, query_mode: str = "first", resolution: tuple[int, int] = (256, 256), stride: int = 5) -> TapVidVideo:
    """Resize one video to the evaluation raster and sample its queries.

    Args:
        name: video name.
        entry: ``{'video', 'points' (normalized), 'occluded'}`` as returned by :func:`load_tapvid_pickle`.
        query_mode: ``'first'`` or ``'strided'``.
        resolution: evaluation raster ``(H, W)``; the TAP-Vid convention is (256, 256).
        stride: query stride of the strided mode.
    """
    h, w = resolution
    raster = entry["points"] * np.array([w, h], dtype=np.float64)  # [N, T, 2]
    if query_mode == "first":
        q, p, o = sample_queries_first(raster, entry["occluded"])
    elif query_mode == "strided":
        q, p, o = sample_queries_strided(raster, entry["occluded"], stride)
    else:
        raise ValueError(f"unknown query_mode {query_mode!r}; use 'first' or 'strided'")
    return TapVidVideo(name, resize_video(entry["video"], resolution), q, p, o)


def write_tapvid_pickle(path: Union[str, os.PathLike], videos: dict[str, dict]) -> None:
    """Write videos ``{name: {'video', 'points' (normalized), 'occluded'}}`` in the DAVIS layout."""
    from ..atomic import atomic_write

    with atomic_write(path) as tmp, open(tmp, "wb") as f:
        pickle.dump({k: {"video": np.asarray(v["video"], np.uint8), "points": np.asarray(v["points"], np.float32),
                         "occluded": np.asarray(v["occluded"], bool)} for k, v in videos.items()}, f)

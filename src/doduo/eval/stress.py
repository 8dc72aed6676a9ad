"""A stress set of real photographs under known warps and lighting changes (seeded, offline).

Each source is one of scikit-image's bundled photographs, resized to ``size`` x ``size``. The target
is the source warped by a known map ``F`` (``target(F(p)) = source(p)``), then relit:

* ``homography``: random perspective warps (corners moved by up to 12 % of the side, plus rotation
  up to ±20°, scale 0.8–1.25 and translation up to 8 %).
* ``nonrigid``: a random similarity plus a smooth displacement field (bicubic upsampling of a 4x4
  grid of N(0, (size/32)²) offsets); rendered by inverting ``F`` with fixed-point iterations.
* lighting (both): gain 0.6–1.4, gamma 0.7–1.4, bias ±0.08, per-channel tint ±8 %, a linear
  illumination ramp ±15 %, Gaussian noise σ = 0.01.

A second set, :func:`make_rotation_set` (issue 23), turns the photographs by 25–60° (either sense) about
a random centre in the middle half of the frame and scales them by ×0.7–1.4 (log-uniform), then relights
them the same way: the motion a camera that rolls or approaches makes, beyond the training motion.

Queries: a grid every 8 px of pixel centres; points whose true target leaves the frame are not
scored. Ground truth positions are exact (the warp is known), up to the renderer's interpolation.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

IMAGES = ("astronaut", "coffee", "chelsea", "rocket", "camera", "immunohistochemistry")


@dataclass
class StressPair:
    """One pair: uint8 ``source``/``target`` ``[S, S, 3]``, ``points`` ``[N, 2]`` and ``truth`` ``[N, 2]``."""

    name: str
    kind: str
    source: np.ndarray
    target: np.ndarray
    points: np.ndarray
    truth: np.ndarray


def photo(name: str, size: int) -> np.ndarray:
    """A scikit-image photograph as uint8 RGB ``[size, size, 3]`` (centre square crop, area resize)."""
    import skimage.data

    img = getattr(skimage.data, name)()
    if img.ndim == 2:
        img = np.repeat(img[..., None], 3, axis=-1)
    img = img[..., :3]
    h, w = img.shape[:2]
    s = min(h, w)
    img = img[(h - s) // 2:(h - s) // 2 + s, (w - s) // 2:(w - s) // 2 + s]
    return cv2.resize(np.ascontiguousarray(img), (size, size), interpolation=cv2.INTER_AREA)


def random_homography(rng: np.random.Generator, size: int) -> np.ndarray:
    """A 3x3 homography mapping source pixels to target pixels."""
    c = (size - 1) / 2.0
    ang, scale = np.deg2rad(rng.uniform(-20, 20)), np.exp(rng.uniform(np.log(0.8), np.log(1.25)))
    shift = rng.uniform(-0.08, 0.08, 2) * size
    sim = cv2.getRotationMatrix2D((c, c), np.rad2deg(ang), scale)
    sim[:, 2] += shift
    corners = np.array([[0, 0], [size - 1, 0], [size - 1, size - 1], [0, size - 1]], np.float32)
    moved = cv2.transform(corners[None], sim)[0] + rng.uniform(-0.12, 0.12, (4, 2)).astype(np.float32) * size
    return cv2.getPerspectiveTransform(corners, moved.astype(np.float32))


def _apply_h(h: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return cv2.perspectiveTransform(pts[None].astype(np.float64), h)[0]


def smooth_field(rng: np.random.Generator, size: int) -> np.ndarray:
    """Displacement ``[size, size, 2]`` (x, y): bicubic upsampling of a 4x4 random grid."""
    coarse = rng.normal(0, size / 32.0, (4, 4, 2)).astype(np.float32)
    return cv2.resize(coarse, (size, size), interpolation=cv2.INTER_CUBIC).astype(np.float64)


def relight(rng: np.random.Generator, img: np.ndarray) -> np.ndarray:
    """Random global and smooth photometric change of a uint8 image."""
    x = img.astype(np.float64) / 255.0
    x = np.clip(x, 0, 1) ** rng.uniform(0.7, 1.4)
    s = img.shape[0]
    ramp_dir = rng.normal(size=2)
    ramp_dir /= np.linalg.norm(ramp_dir)
    yy, xx = np.mgrid[0:s, 0:s] / (s - 1) - 0.5
    ramp = 1 + 0.3 * (ramp_dir[0] * xx + ramp_dir[1] * yy)  # ±15 %
    x = x * rng.uniform(0.6, 1.4) * ramp[..., None] * (1 + rng.uniform(-0.08, 0.08, 3)) + rng.uniform(-0.08, 0.08)
    x = x + rng.normal(0, 0.01, x.shape)
    return (np.clip(x, 0, 1) * 255).round().astype(np.uint8)


def _grid(size: int, step: int = 8) -> np.ndarray:
    g = np.arange(step // 2, size, step, dtype=np.float64)
    xs, ys = np.meshgrid(g, g)
    return np.stack([xs.ravel(), ys.ravel()], -1)  # [N, 2]


def homography_pair(src: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(target, points, truth)`` for a random homography of ``src``."""
    s = src.shape[0]
    h = random_homography(rng, s)
    target = cv2.warpPerspective(src, h, (s, s), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    pts = _grid(s)
    return target, pts, _apply_h(h, pts)


def nonrigid_pair(src: np.ndarray, rng: np.random.Generator, iterations: int = 30) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(target, points, truth)`` for ``F(p) = A p + D(p)`` (similarity A, smooth field D)."""
    s = src.shape[0]
    c = (s - 1) / 2.0
    a = cv2.getRotationMatrix2D((c, c), rng.uniform(-10, 10), np.exp(rng.uniform(np.log(0.9), np.log(1.1))))
    a[:, 2] += rng.uniform(-0.05, 0.05, 2) * s
    field = smooth_field(rng, s).astype(np.float32)  # [S, S, 2]
    a_inv = cv2.invertAffineTransform(a)
    ys, xs = np.mgrid[0:s, 0:s].astype(np.float64)
    q = np.stack([xs, ys], -1)  # target pixels [S, S, 2]
    p = q.copy()
    for _ in range(iterations):  # p = A^-1 (q - D(p))
        d = cv2.remap(field, p[..., 0].astype(np.float32), p[..., 1].astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        r = q - d
        p = r @ a_inv[:, :2].T + a_inv[:, 2]
    target = cv2.remap(src, p[..., 0].astype(np.float32), p[..., 1].astype(np.float32), cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    pts = _grid(s)
    pi = pts.astype(int)
    truth = pts @ a[:, :2].T + a[:, 2] + field[pi[:, 1], pi[:, 0]]
    return target, pts, truth


def rotation_pair(src: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(target, points, truth)`` for a rotation by 25-60 degrees (random sense) and a zoom by x0.7-1.4 about a
    random centre in the middle half of the frame."""
    s = src.shape[0]
    angle = float(rng.choice([-1.0, 1.0]) * rng.uniform(25.0, 60.0))
    scale = float(np.exp(rng.uniform(np.log(0.7), np.log(1.4))))
    centre = rng.uniform(0.25, 0.75, 2) * (s - 1)
    m = cv2.getRotationMatrix2D((float(centre[0]), float(centre[1])), angle, scale)  # [2, 3] source -> target pixels
    target = cv2.warpAffine(src, m, (s, s), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
    pts = _grid(s)
    return target, pts, pts @ m[:, :2].T + m[:, 2]


def make_rotation_set(size: int = 256, images: tuple[str, ...] = IMAGES, per_image: int = 2, seed: int = 1) -> list[StressPair]:
    """``per_image`` rotated-and-zoomed, relit pairs (:func:`rotation_pair`) of each photograph, kind ``"rotation"``."""
    rng = np.random.default_rng(seed)
    pairs = []
    for name in images:
        src = photo(name, size)
        for j in range(per_image):
            target, pts, truth = rotation_pair(src, rng)
            target = relight(rng, target)
            inside = np.all((truth >= 0) & (truth <= size - 1), axis=1)
            pairs.append(StressPair(f"{name}-rotation-{j}", "rotation", src, target, pts[inside], truth[inside]))
    return pairs


def make_stress_set(size: int = 256, images: tuple[str, ...] = IMAGES[:4], per_image: int = 2, seed: int = 0) -> list[StressPair]:
    """``per_image`` homography and ``per_image`` non-rigid pairs for each photograph."""
    rng = np.random.default_rng(seed)
    pairs = []
    for name in images:
        src = photo(name, size)
        for kind, make in (("homography", homography_pair), ("nonrigid", nonrigid_pair)):
            for j in range(per_image):
                target, pts, truth = make(src, rng)
                target = relight(rng, target)
                inside = np.all((truth >= 0) & (truth <= size - 1), axis=1)
                pairs.append(StressPair(f"{name}-{kind}-{j}", kind, src, target, pts[inside], truth[inside]))
    return pairs

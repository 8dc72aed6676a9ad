"""Synthetic motion with exact flow, made from unlabeled images (no labels, no benchmark data).

A pair is rendered from one background image and up to ``max_layers`` foreground layers cut from
other images (FlyingChairs-style). Every surface is a mapping from frame pixels to its own image's
pixels, so the flow of each source pixel is known in closed form:

* background: ``source(p) = I(p + d(p))`` (a smooth non-rigid field ``d``), ``target(q) = I(H q)``
  (a homography ``H`` near the identity plus a translation) -> ``q = H^-1 (p + d(p))``;
* layer k (an affine placement per frame): ``source(p) = J_k(S_k p)``, ``target(q) = J_k(T_k q)``
  -> ``q = T_k^-1 S_k p``; the layer's shape mask decides where it covers what lies below.

Masks: ``in_view`` (the target point lies inside the target frame), ``occluded`` (another surface
covers it in the target), ``valid = in_view & ~occluded & inside the surface's image``. Lighting,
colour, gamma, blur and noise change per frame after rendering (the flow does not change).

Coordinates follow :mod:`doduo.conventions`: (x, y), pixel centres at integers, target = source + flow.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import cv2
import numpy as np


@dataclass(frozen=True)
class MotionRanges:
    """How strong the random motions are (shift and sizes relative to the crop side)."""

    max_shift: float = 0.2  # background translation, share of the crop's longer side
    max_rotation: float = 12.0  # degrees
    scale: tuple[float, float] = (0.8, 1.25)
    perspective: float = 0.06  # corner jitter, share of the crop side
    nonrigid: float = 0.03  # amplitude of the smooth field, share of the crop side
    max_layers: int = 3
    layer_shift: float = 0.25
    layer_rotation: float = 25.0
    photometric: bool = True  # lighting / colour / blur / noise changes
    layer_size: tuple[float, float] = (0.25, 0.6)  # a layer's side, share of the crop's longer side


@dataclass
class SyntheticPair:
    """One rendered pair: uint8 ``src``/``dst`` ``[H, W, 3]``, ``flow`` float32 ``[H, W, 2]`` (x, y),
    bool ``valid``/``in_view``/``occluded`` ``[H, W]``."""

    src: np.ndarray
    dst: np.ndarray
    flow: np.ndarray
    valid: np.ndarray
    in_view: np.ndarray
    occluded: np.ndarray
    surface: Optional[np.ndarray] = None  # int32 [H, W]: the source pixel's surface, 0 = background, k = layer k


def _pixel_grid(h: int, w: int) -> np.ndarray:
    """Homogeneous pixel-centre coordinates ``[3, H*W]`` (x, y, 1)."""
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float64)
    return np.stack([xs.ravel(), ys.ravel(), np.ones(h * w)])


def _apply(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Projective map ``m`` [3, 3] of homogeneous points [3, N] -> [2, N]."""
    q = m @ pts
    return q[:2] / q[2:3]


def _similarity(angle_deg: float, scale: float, tx: float, ty: float, cx: float, cy: float) -> np.ndarray:
    """3x3 map rotating/scaling about (cx, cy), then translating by (tx, ty)."""
    a = np.deg2rad(angle_deg)
    c, s = scale * np.cos(a), scale * np.sin(a)
    return np.array([[c, -s, cx - c * cx + s * cy + tx], [s, c, cy - s * cx - c * cy + ty], [0, 0, 1.0]])


def random_homography(rng: np.random.Generator, h: int, w: int, r: MotionRanges) -> np.ndarray:
    """A target->source homography ``H`` [3, 3]: similarity + translation + corner jitter."""
    side = max(h, w)
    sim = _similarity(rng.uniform(-r.max_rotation, r.max_rotation), float(np.exp(rng.uniform(*np.log(r.scale)))),
                      *(rng.uniform(-r.max_shift, r.max_shift, 2) * side), (w - 1) / 2, (h - 1) / 2)
    src = np.array([[0, 0], [w - 1, 0], [w - 1, h - 1], [0, h - 1]], dtype=np.float64)
    moved = _apply(sim, np.vstack([src.T, np.ones(4)])).T + rng.uniform(-r.perspective, r.perspective, (4, 2)) * side
    # target corners `moved` show what the source shows at `src`: H maps target -> source coordinates
    return cv2.getPerspectiveTransform(moved.astype(np.float32), src.astype(np.float32)).astype(np.float64)


def smooth_field(rng: np.random.Generator, h: int, w: int, amplitude: float) -> np.ndarray:
    """A smooth random displacement ``[2, H, W]`` (pixels): coarse Gaussian noise, bicubic upsampling."""
    gh, gw = int(rng.integers(2, 5)), int(rng.integers(2, 6))
    coarse = rng.normal(0.0, amplitude, (2, gh, gw)).astype(np.float32)
    return np.stack([cv2.resize(c, (w, h), interpolation=cv2.INTER_CUBIC) for c in coarse]).astype(np.float64)


def random_shape(rng: np.random.Generator, size: int) -> np.ndarray:
    """A random blob mask float32 ``[size, size]`` in [0, 1]: a star-like polygon, slightly smoothed."""
    n = int(rng.integers(5, 13))
    ang = np.sort(rng.uniform(0, 2 * np.pi, n))
    rad = rng.uniform(0.45, 1.0, n) * size * 0.48
    pts = np.stack([size / 2 + rad * np.cos(ang), size / 2 + rad * np.sin(ang)], 1)
    mask = np.zeros((size, size), np.uint8)
    cv2.fillPoly(mask, [np.round(pts).astype(np.int32)], 255)
    return cv2.GaussianBlur(mask, (0, 0), 1.0).astype(np.float32) / 255.0


def _remap(img: np.ndarray, xy: np.ndarray, h: int, w: int, border: int = cv2.BORDER_REFLECT_101) -> np.ndarray:
    """Sample ``img`` at pixel points ``xy`` [2, H*W] (bilinear) -> ``[H, W, C]`` (or ``[H, W]``)."""
    mx = xy[0].reshape(h, w).astype(np.float32)
    my = xy[1].reshape(h, w).astype(np.float32)
    return cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=border)


def _inside(xy: np.ndarray, h: int, w: int) -> np.ndarray:
    """Points [2, N] within an h x w image's pixel area (x in [-0.5, w - 0.5])."""
    return (xy[0] >= -0.5) & (xy[0] <= w - 0.5) & (xy[1] >= -0.5) & (xy[1] <= h - 0.5)


def relight(rng: np.random.Generator, img: np.ndarray) -> np.ndarray:
    """Random lighting / colour / gamma / blur / noise change of a uint8 image (same shape)."""
    x = img.astype(np.float32) / 255.0
    h, w = x.shape[:2]
    gain = rng.uniform(0.65, 1.35) * rng.uniform(0.9, 1.1, 3)  # brightness and colour balance
    ramp_dir = rng.normal(size=2)
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    ramp = ((xs / w - 0.5) * ramp_dir[0] + (ys / h - 0.5) * ramp_dir[1]) * rng.uniform(0.0, 0.5)  # a light gradient
    x = x * gain[None, None] * (1.0 + ramp)[..., None]
    x = np.clip(x, 0.0, 1.0) ** rng.uniform(0.75, 1.33)
    if rng.random() < 0.3:
        x = cv2.GaussianBlur(x, (0, 0), rng.uniform(0.4, 1.5))
    if rng.random() < 0.5:
        x = x + rng.normal(0.0, rng.uniform(0.0, 0.03), x.shape).astype(np.float32)
    return (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def render_pair(rng: np.random.Generator, background: np.ndarray, layers: Sequence[np.ndarray], size: tuple[int, int],
                ranges: MotionRanges = MotionRanges()) -> SyntheticPair:
    """Render a pair of ``size`` (H, W) with exact flow.

    Args:
        rng: the random generator (the pair is a pure function of its state).
        background: uint8 RGB ``[Hb, Wb, 3]`` with ``Hb >= H``, ``Wb >= W``; a random window of it is used.
        layers: uint8 RGB images, one foreground layer cut from each (any size; at most
            ``ranges.max_layers`` are used, the caller draws how many).
        size: output (H, W).
        ranges: motion and appearance ranges.
    """
    h, w = size
    bh, bw = background.shape[:2]
    if bh < h or bw < w:
        raise ValueError(f"background {bh}x{bw} smaller than the pair size {h}x{w}")
    side = max(h, w)
    pts = _pixel_grid(h, w)  # [3, N]
    off = np.array([[rng.integers(bh - h + 1)], [rng.integers(bw - w + 1)]], dtype=np.float64)[::-1]  # (x, y) window
    # background surface: frame pixel -> background pixel is "+ off"
    d = smooth_field(rng, h, w, ranges.nonrigid * side).reshape(2, -1) if ranges.nonrigid > 0 else np.zeros((2, h * w))
    hmg = random_homography(rng, h, w, ranges)
    src_pt = pts[:2] + d  # [2, N] source pixel -> background frame coordinates
    src_img = _remap(background, src_pt + off, h, w)
    tgt_of_src = _apply(np.linalg.inv(hmg), np.vstack([src_pt, np.ones(h * w)]))  # [2, N]
    tgt_img = _remap(background, _apply(hmg, pts) + off, h, w)
    src_ok = _inside(src_pt + off, bh, bw)
    # surface ids: 0 = background, k + 1 = layer k (painted bottom to top)
    src_id = np.zeros(h * w, np.int32)
    tgt_id = np.zeros(h * w, np.int32)
    flow_to = tgt_of_src.copy()
    for k, tex in enumerate(layers[:ranges.max_layers]):
        ls = int(rng.uniform(*ranges.layer_size) * side)  # layer side in frame pixels
        if tex.shape[0] < ls or tex.shape[1] < ls:
            tex = cv2.resize(tex, (max(ls, tex.shape[1]), max(ls, tex.shape[0])))
        ty, tx = int(rng.integers(tex.shape[0] - ls + 1)), int(rng.integers(tex.shape[1] - ls + 1))
        tex = np.ascontiguousarray(tex[ty:ty + ls, tx:tx + ls])
        shape = random_shape(rng, ls)
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        # layer -> frame placements (source, target); their inverses map frame pixels to layer pixels
        place_s = _similarity(rng.uniform(-180, 180), 1.0, cx - ls / 2, cy - ls / 2, ls / 2, ls / 2)
        motion = _similarity(rng.uniform(-ranges.layer_rotation, ranges.layer_rotation),
                             float(np.exp(rng.uniform(*np.log(ranges.scale)))),
                             *(rng.uniform(-ranges.layer_shift, ranges.layer_shift, 2) * side), cx, cy)
        place_t = motion @ place_s
        s_inv, t_inv = np.linalg.inv(place_s), np.linalg.inv(place_t)
        layer_s = _apply(s_inv, pts)  # [2, N] layer coordinates of source pixels
        layer_t = _apply(t_inv, pts)
        cover_s = _remap(shape, layer_s, h, w, cv2.BORDER_CONSTANT).ravel() > 0.5
        cover_t = _remap(shape, layer_t, h, w, cv2.BORDER_CONSTANT).ravel() > 0.5
        src_img.reshape(-1, 3)[cover_s] = _remap(tex, layer_s, h, w).reshape(-1, 3)[cover_s]
        tgt_img.reshape(-1, 3)[cover_t] = _remap(tex, layer_t, h, w).reshape(-1, 3)[cover_t]
        flow_to[:, cover_s] = _apply(place_t, np.vstack([layer_s[:, cover_s], np.ones(int(cover_s.sum()))]))
        src_ok[cover_s] = True
        src_id[cover_s] = k + 1
        tgt_id[cover_t] = k + 1
    in_view = _inside(flow_to, h, w)
    qx = np.clip(np.round(flow_to[0]), 0, w - 1).astype(np.int64)
    qy = np.clip(np.round(flow_to[1]), 0, h - 1).astype(np.int64)
    occluded = in_view & (tgt_id[qy * w + qx] != src_id)
    valid = in_view & ~occluded & src_ok
    flow = (flow_to - pts[:2]).T.reshape(h, w, 2).astype(np.float32)
    if ranges.photometric:
        src_img = relight(rng, src_img) if rng.random() < 0.5 else src_img
        tgt_img = relight(rng, tgt_img)
    return SyntheticPair(src_img, tgt_img, flow, valid.reshape(h, w), in_view.reshape(h, w), occluded.reshape(h, w),
                         src_id.reshape(h, w))


def fit_background(img: np.ndarray, size: tuple[int, int], rng: np.random.Generator,
                   zoom: tuple[float, float] = (1.0, 1.6)) -> np.ndarray:
    """Resize ``img`` so that it covers ``size`` (H, W) times a random zoom (keeps the aspect ratio)."""
    h, w = size
    s = max(h / img.shape[0], w / img.shape[1]) * rng.uniform(*zoom)
    out = (max(w, int(np.ceil(img.shape[1] * s))), max(h, int(np.ceil(img.shape[0] * s))))
    return cv2.resize(img, out, interpolation=cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR)


def flow_at_cells(flow: np.ndarray, valid: np.ndarray, stride: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """The flow at the 1/``stride`` grid cells, in grid cells: ``([h, w, 2], valid [h, w])``.

    A cell's centre is pixel ``(stride*j + (stride-1)/2, ...)``; its flow is the mean over the cell's
    valid pixels (exact at the centre for affine motion), divided by ``stride``. A cell counts as
    valid when all its pixels are.
    """
    h, w = valid.shape[0] // stride, valid.shape[1] // stride
    v = valid[:h * stride, :w * stride].reshape(h, stride, w, stride).astype(np.float32)
    f = flow[:h * stride, :w * stride].reshape(h, stride, w, stride, 2)
    n = v.sum((1, 3))  # [h, w]
    mean = (f * v[..., None]).sum((1, 3)) / np.maximum(n, 1)[..., None]
    return (mean / stride).astype(np.float32), n == stride * stride

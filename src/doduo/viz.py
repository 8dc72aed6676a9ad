"""Visualisations: flow colour images, correspondence drawings, warped images."""
from __future__ import annotations

from typing import Optional

import cv2
import numpy as np


# Segment lengths of the Middlebury flow colour wheel (Baker et al., "A Database and Evaluation
# Methodology for Optical Flow", IJCV 2011): red->yellow, yellow->green, green->cyan, cyan->blue,
# blue->magenta, magenta->red. The short segments keep perceptually similar hues close together.
WHEEL_SEGMENTS = (15, 6, 4, 11, 13, 6)


def color_wheel() -> np.ndarray:
    """The Middlebury flow colour wheel: float RGB in [0, 255], ``[55, 3]``, starting at pure red.

    Within each segment one channel ramps in ``floor(255 * i / n)`` steps (i = 0..n-1) while the
    other stays at 255 (or 0): red -> yellow -> green -> cyan -> blue -> magenta -> back to red.
    """
    ramps = []
    # (channel that changes, rising?) and the channel held at 255 for each segment
    plan = ((1, True, 0), (0, False, 1), (2, True, 1), (1, False, 2), (0, True, 2), (2, False, 0))
    for n, (ch, rising, full) in zip(WHEEL_SEGMENTS, plan):
        seg = np.zeros((n, 3))
        step = np.floor(255.0 * np.arange(n) / n)
        seg[:, ch] = step if rising else 255.0 - step
        seg[:, full] = 255.0
        ramps.append(seg)
    return np.concatenate(ramps)


def flow_to_color(flow: np.ndarray, max_mag: Optional[float] = None) -> np.ndarray:
    """Flow [2, H, W] (x, y) -> uint8 RGB [H, W, 3] in the standard Middlebury colour coding.

    The direction picks the colour on :func:`color_wheel` (image axes, y down: +x red, +y
    orange-yellow, -x cyan-blue, -y blue-violet) and the magnitude its saturation: zero flow is
    white, ``max_mag`` the full colour; longer vectors keep the full colour darkened to 75 %, as in
    the reference code. Non-finite vectors are black. ``max_mag`` defaults to the 99th percentile of
    the finite magnitudes (the reference code uses the maximum; a percentile keeps a few wild
    vectors from washing out the image).
    """
    h = flow.shape[1]
    rows = max(1, ROW_BLOCK // max(1, flow.shape[2]))  # bounded memory at any size: rows of pixels at a time
    if max_mag is None:
        good = np.concatenate([_magnitude(flow[:, r:r + rows])[1] for r in range(0, h, rows)])
        max_mag = float(np.percentile(good, 99, overwrite_input=True)) if good.size else 1.0  # no copy
    out = np.empty(flow.shape[1:] + (3,), np.uint8)  # [H, W, 3]
    for r in range(0, h, rows):
        out[r:r + rows] = _colorize(flow[:, r:r + rows], max_mag)
    return out


ROW_BLOCK = 1 << 20  # pixels coloured per block by flow_to_color


def flow_key(side: int = 64) -> np.ndarray:
    """The colour key of :func:`flow_to_color`: uint8 RGB [side, side, 3], a disc of the colour wheel
    (direction = hue, white centre, full colour at the rim = ``max_mag``), white outside the disc."""
    c = (side - 1) / 2.0
    ys, xs = np.mgrid[0:side, 0:side].astype(np.float64)
    fx, fy = xs - c, ys - c
    key = flow_to_color(np.stack([fx, fy]), max_mag=c)
    key[np.hypot(fx, fy) > c] = 255
    return key


def with_flow_key(picture: np.ndarray, side: int = 64, margin: int = 8) -> np.ndarray:
    """``picture`` [H, W, 3] (a :func:`flow_to_color` image) with :func:`flow_key` in its top-right corner
    (in place; left as is when the picture is too small to hold it)."""
    h, w = picture.shape[:2]
    side = min(side, h // 3, w // 3)
    if side < 16:
        return picture
    picture[margin:margin + side, w - margin - side:w - margin] = flow_key(side)
    return picture


def _magnitude(flow: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(mag, finite magnitudes, fx, fy, bad)`` of a flow block [2, h, W] in float64 (non-finite -> 0)."""
    fx, fy = flow[0].astype(np.float64), flow[1].astype(np.float64)
    bad = ~(np.isfinite(fx) & np.isfinite(fy))
    fx, fy = np.where(bad, 0.0, fx) + 0.0, np.where(bad, 0.0, fy) + 0.0  # + 0.0 turns -0.0 into 0.0
    mag = np.hypot(fx, fy)
    return mag, mag[~bad], fx, fy, bad


def _colorize(flow: np.ndarray, max_mag: float) -> np.ndarray:
    """uint8 RGB [h, W, 3] of a flow block [2, h, W] (see :func:`flow_to_color`)."""
    mag, _, fx, fy, bad = _magnitude(flow)
    rad = mag / max(max_mag, 1e-6)
    wheel = color_wheel()
    n = len(wheel)
    # angle of the vector measured so that +x lands on wheel index 0 (red) and the index grows
    # with the angle in image axes (+x -> +y -> -x -> -y)
    pos = (np.arctan2(-fy, -fx) / np.pi + 1.0) / 2.0 * (n - 1)  # [0, n - 1]
    k0 = np.floor(pos).astype(np.int64)
    k1 = (k0 + 1) % n
    frac = (pos - k0)[..., None]
    col = ((1.0 - frac) * wheel[k0 % n] + frac * wheel[k1]) / 255.0  # [h, W, 3] in [0, 1]
    inside = (rad <= 1.0)[..., None]
    col = np.where(inside, 1.0 - rad[..., None] * (1.0 - col), col * 0.75)
    col[bad] = 0.0
    return np.round(255.0 * np.clip(col, 0.0, 1.0)).astype(np.uint8)


def draw_matches(src: np.ndarray, dst: np.ndarray, p_src: np.ndarray, p_dst: np.ndarray,
                 radius: int = 3, confidence: Optional[np.ndarray] = None) -> np.ndarray:
    """Side-by-side RGB [H, W1 + W2, 3] with lines between matched points [N, 2] (x, y).

    Without ``confidence`` each match has its own hue. With ``confidence`` [N] in [0, 1], matches are
    coloured from red (0) through yellow to green (1) (matplotlib's ``RdYlGn``); those below 0.5 get
    a hollow source circle and no line, and a key is drawn in the lower left corner.
    """
    h = max(src.shape[0], dst.shape[0])
    canvas = np.zeros((h, src.shape[1] + dst.shape[1], 3), np.uint8)
    canvas[: src.shape[0], : src.shape[1]] = src
    canvas[: dst.shape[0], src.shape[1]:] = dst
    n = len(p_src)
    if confidence is None:
        hues = (np.arange(n) * 180 / max(n, 1)).astype(np.uint8)
        colors = cv2.cvtColor(np.stack([hues, np.full(n, 255, np.uint8), np.full(n, 255, np.uint8)], 1)[None], cv2.COLOR_HSV2RGB)[0]
        trusted = np.ones(n, bool)
    else:
        conf = np.clip(np.asarray(confidence, np.float64).reshape(-1), 0, 1)
        colors, trusted = _trust_colors(conf), conf >= 0.5
    off = np.array([src.shape[1], 0], np.float32)
    for i, (a, b) in enumerate(zip(p_src, p_dst + off)):
        c = tuple(int(v) for v in colors[i])
        pa, pb = tuple(int(round(v)) for v in a), tuple(int(round(v)) for v in b)
        if trusted[i]:
            cv2.line(canvas, pa, pb, c, 1, cv2.LINE_AA)
            cv2.circle(canvas, pb, radius, c, -1, cv2.LINE_AA)
        cv2.circle(canvas, pa, radius, c, -1 if trusted[i] else 1, cv2.LINE_AA)
    if confidence is not None:
        _confidence_key(canvas)
    return canvas


def _trust_colors(conf: np.ndarray) -> np.ndarray:
    """uint8 RGB [N, 3] of confidences [N] in [0, 1] on matplotlib's RdYlGn colour map."""
    from matplotlib import colormaps

    return (colormaps["RdYlGn"](conf)[:, :3] * 255).round().astype(np.uint8)


def _confidence_key(canvas: np.ndarray) -> None:
    """Draw a confidence colour bar (0 ... 1) in the lower left corner of ``canvas`` [H, W, 3], in place."""
    h, w = canvas.shape[:2]
    bw, bh = min(160, w // 3), 10
    if h < 4 * bh or bw < 40:
        return  # too small a picture for a key
    x0, y0 = 8, h - bh - 22
    bar = _trust_colors(np.linspace(0, 1, bw))  # [bw, 3]
    canvas[y0 - 16:h - 4, x0 - 4:x0 + bw + 4] = 0
    canvas[y0:y0 + bh, x0:x0 + bw] = bar[None]
    for text, x in (("0", x0), ("confidence", x0 + bw // 2 - 34), ("1", x0 + bw - 8)):
        cv2.putText(canvas, text, (x, y0 + bh + 12), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1, cv2.LINE_AA)

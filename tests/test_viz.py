"""Flow colours in the standard Middlebury colour coding (Baker et al. 2011)."""
from __future__ import annotations

import colorsys

import numpy as np
import pytest

from doduo.viz import color_wheel, flow_to_color


def _color(u: float, v: float, max_mag: float = 1.0) -> np.ndarray:
    return flow_to_color(np.array([u, v], np.float32).reshape(2, 1, 1), max_mag=max_mag)[0, 0].astype(int)


def test_wheel_layout():
    w = color_wheel()
    assert w.shape == (55, 3)
    # segment starts: red, yellow, green, cyan, blue, magenta
    starts = {0: (255, 0, 0), 15: (255, 255, 0), 21: (0, 255, 0), 25: (0, 255, 255), 36: (0, 0, 255), 49: (255, 0, 255)}
    for i, rgb in starts.items():
        assert tuple(w[i]) == rgb, i
    assert tuple(w[1]) == (255, 17, 0)  # floor(255 / 15)
    assert tuple(w[54]) == (255, 0, 43)  # last step of magenta -> red: 255 - floor(255 * 5 / 6)


def test_zero_flow_is_white_and_axes_colours():
    assert tuple(_color(0, 0)) == (255, 255, 255)
    assert tuple(_color(1, 0)) == (255, 0, 0)  # +x: red
    assert tuple(_color(1, -0.0)) == (255, 0, 0)  # the sign of a zero component does not matter
    r, g, b = _color(0, 1)  # +y (down in the image): between red and yellow, near yellow
    assert r == 255 and 200 < g < 255 and b == 0
    r, g, b = _color(-1, 0)  # -x: cyan-blue
    assert r == 0 and 150 < g < 255 and b == 255
    r, g, b = _color(0, -1)  # -y: blue-violet
    assert 50 < r < 128 and g == 0 and b == 255


def test_saturation_follows_magnitude():
    half = _color(0.5, 0)
    assert tuple(half) == (255, 128, 128)  # halfway between white and red
    assert tuple(_color(2, 0)) == (191, 0, 0)  # beyond max_mag: the full colour at 75 %
    assert tuple(_color(3, 0, max_mag=6)) == tuple(half)  # scale-free


def test_hue_order_around_the_wheel():
    """Hue grows monotonically with the flow's angle in image axes: red, yellow, green, cyan, blue, magenta."""
    theta = np.linspace(0, 2 * np.pi, 361)[:-1]
    flow = np.stack([np.cos(theta), np.sin(theta)])[:, None, :]  # [2, 1, 360]
    rgb = flow_to_color(flow, max_mag=1.0)[0] / 255.0
    hue = np.unwrap(np.array([colorsys.rgb_to_hsv(*c)[0] for c in rgb]) * 2 * np.pi) / (2 * np.pi)
    assert np.all(np.diff(hue) >= -1e-3)
    assert hue[0] == pytest.approx(0.0) and 0.93 < hue[-1] - hue[0] < 1.0  # one turn, 359 of 360 degrees
    idx = [int(np.argmin(np.abs(hue - k / 6))) for k in range(6)]  # red, yellow, green, cyan, blue, magenta
    assert idx == sorted(idx) and len(set(idx)) == 6


def test_non_finite_and_default_scale():
    flow = np.zeros((2, 4, 4), np.float32)
    flow[0, 0, 0] = np.nan
    flow[0, 1:] = 2.0
    img = flow_to_color(flow)
    assert img.shape == (4, 4, 3) and img.dtype == np.uint8
    assert tuple(img[0, 0]) == (0, 0, 0)
    assert tuple(img[3, 3]) == (255, 0, 0)  # the 99th percentile magnitude is the full colour

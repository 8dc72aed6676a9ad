"""OpenCV DIS / Farneback: known translations of a real photograph are recovered."""
import numpy as np
import pytest
import skimage.data

from doduo.baselines.opencv_flow import DISFlow, FarnebackFlow
from doduo.hub import build


def _pair(dx, dy, size=192):
    img = skimage.data.astronaut()
    y0, x0 = 120, 140
    src = img[y0:y0 + size, x0:x0 + size]
    dst = img[y0 - dy:y0 - dy + size, x0 - dx:x0 - dx + size]  # content moves by (+dx, +dy)
    return src, dst


@pytest.mark.parametrize("cls,tol", [(DISFlow, 0.3), (FarnebackFlow, 0.3)])
@pytest.mark.parametrize("shift", [(3, -2), (6, 4)])
def test_recovers_translation(cls, tol, shift):
    src, dst = _pair(*shift)
    flow = cls().flow(src, dst)[0, :, 32:-32, 32:-32]  # [2, h, w], away from borders
    assert flow.shape[0] == 2
    assert abs(flow[0].median().item() - shift[0]) < tol
    assert abs(flow[1].median().item() - shift[1]) < tol


def test_match_and_registry():
    src, dst = _pair(5, 3)
    model = build("dis")
    assert isinstance(model, DISFlow)
    pts = np.array([[60.0, 70.0], [120.0, 100.0]])
    res = model.match(src, dst, pts)
    np.testing.assert_allclose(res.points.numpy(), pts + [5, 3], atol=0.5)
    assert isinstance(build("farneback"), FarnebackFlow)
    with pytest.raises(ValueError, match="preset"):
        DISFlow(preset="slow")

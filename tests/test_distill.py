"""The distillation teacher (doduo.train.distill): the refined hybrid's forward-backward-consistent flow as
labels of a real pair, on a known shift of a photograph."""
from __future__ import annotations

import numpy as np
import pytest
import torch

from doduo.pretrained import bundled_weights
from doduo.train.config import load_config
from doduo.train.distill import Teacher

BUNDLED = bundled_weights()


def shifted_pair(dx: int, dy: int, size=(192, 256)) -> tuple[torch.Tensor, torch.Tensor]:
    """A photo crop and the crop ``dx, dy`` pixels further right/down: the source's flow is ``(-dx, -dy)``."""
    from skimage.data import chelsea

    img = torch.from_numpy(chelsea()).permute(2, 0, 1).float() / 255.0  # [3, 300, 451]
    h, w = size
    y0, x0 = 40, 80
    return img[None, :, y0:y0 + h, x0:x0 + w], img[None, :, y0 + dy:y0 + dy + h, x0 + dx:x0 + dx + w]


def test_teacher_labels_a_known_shift_and_not_what_leaves_the_view():
    teacher = Teacher(str(BUNDLED), "cpu", round_trip=2.0)
    src, dst = shifted_pair(6, -4)
    t = teacher.targets(src, dst)
    flow, valid = t["flow"][0], t["valid"][0]  # [2, H, W], [H, W]
    assert flow.shape == (2, 192, 256) and valid.shape == (192, 256)
    truth = torch.tensor([-6.0, 4.0])[:, None, None]
    err = (flow - truth).norm(dim=0)  # [H, W]
    assert valid.float().mean() > 0.8  # a rigid shift: nearly everything is consistent
    assert err[valid].median() < 0.5 and (err[valid] < 1.0).float().mean() > 0.9
    assert not valid[:, :5].any()  # the first columns leave the view (x - 6 < -0.5)
    assert not valid[-3:].any()  # and the last rows (y + 4 > H - 0.5)


def test_teacher_cells_are_the_cells_of_its_flow():
    from doduo.train.synthetic import flow_at_cells

    teacher = Teacher(str(BUNDLED), "cpu", round_trip=2.0)
    src, dst = shifted_pair(8, 0)
    t = teacher.targets(src, dst)
    cells, ok = flow_at_cells(t["flow"][0].permute(1, 2, 0).numpy(), t["valid"][0].numpy())
    assert t["flow_cells"].shape == (1, 2, 24, 32) and t["valid_cells"].shape == (1, 24, 32)
    assert np.allclose(t["flow_cells"][0].permute(1, 2, 0).numpy(), cells) and np.array_equal(t["valid_cells"][0].numpy(), ok)
    assert abs(float(t["flow_cells"][0, 0][t["valid_cells"][0]].median()) + 1.0) < 0.1  # -8 px = -1 cell


def test_distillation_settings_are_checked():
    with pytest.raises(ValueError, match="teacher"):
        load_config(None, ["loss.distill=1.0"])
    with pytest.raises(ValueError, match="distill_round_trip"):
        load_config(None, ["loss.distill_round_trip=0"])
    with pytest.raises(ValueError, match="round_trip"):
        Teacher(str(BUNDLED), "cpu", round_trip=0.0)

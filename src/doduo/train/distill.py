"""Label-free self-training on real video: the refined hybrid's consistent flow as the network's target.

The teacher is a frozen copy of a trained network refined by OpenCV DIS at the default's working size
(what ``doduo.load()`` ships, without test-time rotations). On a real video pair it predicts both
directions; the pixels whose forward-backward round trip misses by at most ``round_trip`` pixels and
whose target lies in the image are its labels, and the student is trained on them with the supervised
flow loss of the synthetic pairs (:func:`doduo.train.losses.flow_loss`). Where the teacher is unsure
(occlusions, textureless regions) there is no label, and the paper's self-supervised terms still apply.
"""
from __future__ import annotations

import numpy as np
import torch

from ..conventions import coords_grid, outside_image, round_trip_error
from .synthetic import flow_at_cells


class Teacher:
    """The refined hybrid (network + DIS) of weights file ``weights``, frozen, on ``device``.

    Args:
        weights: a Doduo weights file (.safetensors), e.g. the run's ``model.init``.
        device: where its network runs (the refinement runs on the CPU).
        round_trip: largest forward-backward miss (pixels) of a labelled pixel.
    """

    def __init__(self, weights: str, device: "str | torch.device", round_trip: float) -> None:
        from ..loading import load_model
        from ..pretrained import DEFAULT_NETWORK_SIZE

        if not round_trip > 0:
            raise ValueError(f"loss.distill_round_trip must be > 0 pixels, got {round_trip}")
        self.model = load_model(weights, device=str(device), refine="dis", **DEFAULT_NETWORK_SIZE)
        self.model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.round_trip = float(round_trip)

    @torch.no_grad()
    def targets(self, src01: torch.Tensor, dst01: torch.Tensor) -> dict[str, torch.Tensor]:
        """Labels of pairs ``src01``, ``dst01`` [B, 3, H, W] (values in [0, 1]).

        Returns ``flow`` [B, 2, H, W] (pixels), ``valid`` [B, H, W] (consistent and in view), and their 1/8-grid
        versions ``flow_cells`` [B, 2, h, w] (grid cells) and ``valid_cells`` [B, h, w], as a synthetic batch has.
        """
        fwd, bwd = self.model._predict_bidirectional(src01, dst01)
        flow = fwd.flow.float()  # [B, 2, H, W]
        b, _, h, w = flow.shape
        there = (coords_grid(b, h, w, flow.device) + flow).permute(0, 2, 3, 1)  # [B, H, W, 2] (x, y)
        valid = (round_trip_error(flow, bwd.flow.float()) <= self.round_trip) & ~outside_image(there, (h, w))  # [B, H, W]
        cells = [flow_at_cells(f.permute(1, 2, 0).cpu().numpy(), v.cpu().numpy()) for f, v in zip(flow, valid)]
        flow_cells = torch.from_numpy(np.stack([c for c, _ in cells])).permute(0, 3, 1, 2).to(flow.device)  # [B, 2, h, w]
        valid_cells = torch.from_numpy(np.stack([ok for _, ok in cells])).to(flow.device)  # [B, h, w]
        return {"flow": flow, "valid": valid, "flow_cells": flow_cells, "valid_cells": valid_cells}

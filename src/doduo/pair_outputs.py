"""Everything `doduo match` writes for one image pair (library function behind the CLI)."""
from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np
from PIL import Image

from .base import CorrespondenceModel
from .conventions import warp
from .io import ImageLike, to_pair, write_flo
from .viz import draw_matches, flow_to_color, grid_points


def write_pair_outputs(model: CorrespondenceModel, src: ImageLike, dst: ImageLike, out_dir: Union[str, Path],
                       n_points: int = 60, log: Optional[Callable[[str], None]] = None) -> dict:
    """Compute the flow src -> dst and write it with visualisations to ``out_dir``.

    The network runs once (one :meth:`~doduo.base.CorrespondenceModel.predict`); every file,
    the sampled matches included (:meth:`~doduo.base.CorrespondenceModel.match_from`), is
    derived from that result.

    Files: ``flow.npy`` ([2, H, W] float32, x then y), ``flow.flo`` (Middlebury), ``flow.png``
    (colour), ``matches.png`` (sampled correspondences), ``warped.png`` (target warped into the
    source frame), ``summary.json``. Returns the summary. ``log``, when given, receives one-line
    status messages (what runs, how long it took, what is written).
    """
    say = log or (lambda msg: None)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    a, b = to_pair(src, dst)
    hw = tuple(a.shape[-2:])
    wh, ww = model.working_size(*hw)
    say(f"running {getattr(model, 'name', type(model).__name__)} on the {hw[1]}x{hw[0]} pair at a {ww}x{wh} "
        "working resolution (one network pass) ...")
    t0 = time.perf_counter()
    res = model.predict(a, b)
    say(f"inference took {time.perf_counter() - t0:.1f} s; writing {out}/ ...")
    flow = res.flow[0].cpu().numpy()  # [2, H, W]
    np.save(out / "flow.npy", flow)
    write_flo(out / "flow.flo", flow)
    Image.fromarray(flow_to_color(flow)).save(out / "flow.png")
    a8 = (a[0].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    b8 = (b[0].permute(1, 2, 0).numpy() * 255).round().astype(np.uint8)
    warped = warp(b[:1], res.flow[:1].cpu())[0].permute(1, 2, 0).clamp(0, 1).numpy()
    Image.fromarray((warped * 255).round().astype(np.uint8)).save(out / "warped.png")
    pts = grid_points(*a8.shape[:2], n_points)
    m = model.match_from(res, pts)  # the matches of the same pass, no second run
    Image.fromarray(draw_matches(a8, b8, pts, m.points.numpy())).save(out / "matches.png")
    summary = {
        "model": getattr(model, "name", type(model).__name__),
        "size": list(a8.shape[:2]),
        "working_size": list(model.working_size(*a8.shape[:2])),
        "mean_flow_xy": [float(flow[0].mean()), float(flow[1].mean())],
        "median_confidence": float(m.confidence.median()),
        "files": sorted(p.name for p in out.iterdir()) + ["summary.json"],
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary

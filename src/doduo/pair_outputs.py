"""Everything `doduo match` writes for one image pair (library function behind the CLI)."""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Callable, Optional, Union

import numpy as np
import torch
from PIL import Image

from .interface import CorrespondenceModel
from .conventions import grid_points, warp_blocks
from .io import ImageLike, to_pair, write_flo
from .viz import draw_matches, flow_to_color, with_flow_key

BLOCK_ROWS = 256  # picture conversions and warped.png run in blocks of rows (bounded memory for huge inputs)
PAIR_FILES = ("flow.npy", "flow.flo", "flow.png", "confidence.npy", "visible.npy", "warped.png", "matches.png",
              "summary.json")  # what is written


def write_pair_outputs(model: CorrespondenceModel, src: ImageLike, dst: ImageLike, out_dir: Union[str, Path],
                       n_points: int = 60, log: Optional[Callable[[str], None]] = None) -> dict:
    """Compute the flow src -> dst and write it with visualisations to ``out_dir``.

    The network runs once (one :meth:`~doduo.interface.CorrespondenceModel.predict`); every file,
    the sampled matches included (:meth:`~doduo.interface.CorrespondenceModel.match_from`), is
    derived from that result.

    Files: ``flow.npy`` ([2, H, W] float32, x then y), ``flow.flo`` (Middlebury), ``flow.png``
    (colour), ``confidence.npy`` ([H, W] float32, :mod:`doduo.confidence`), ``visible.npy`` ([H, W]
    bool), ``matches.png`` (sampled correspondences coloured by confidence), ``warped.png`` (target
    warped into the source frame), ``summary.json`` (with the confidence's distribution). Returns the summary. ``log``, when given, receives one-line
    status messages (what runs, how long it took, what is written).
    """
    say = log or (lambda msg: None)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ValueError(f"output folder {out} exists and is not a folder; give a folder path")
    a, b = to_pair(src, dst)
    hw = tuple(a.shape[-2:])
    say(f"running {model.name} on the {hw[1]}x{hw[0]} pair: {model.describe_sizes(*hw)} ...")
    t0 = time.perf_counter()
    res = model.predict(a, b)
    say(f"inference took {time.perf_counter() - t0:.1f} s; writing {out}/ ...")
    out.parent.mkdir(parents=True, exist_ok=True)
    for old in sorted(out.parent.glob(f".{out.name}.partial-*")):  # a run killed without clean-up left its staging
        if old.is_dir():
            say(f"an earlier run into {out} was interrupted before it finished: removing its staging folder {old.name}")
            shutil.rmtree(old, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(prefix=f".{out.name}.partial-", dir=out.parent))  # complete-or-absent: staged here
    try:
        summary = _write_staged(model, res, a, b, stage, n_points)
        _publish(stage, out, summary["files"])
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return summary


def _publish(stage: Path, out: Path, files: list[str]) -> None:
    """Move the staged files into ``out`` (created only now), ``summary.json`` last.

    Each move is an atomic rename on one file system; an old ``summary.json`` is removed first, so a
    folder interrupted while being filled never holds a summary that does not describe its files.
    """
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").unlink(missing_ok=True)
    for name in sorted(files, key=lambda n: n == "summary.json"):
        os.replace(stage / name, out / name)


def _write_staged(model: CorrespondenceModel, res, a: torch.Tensor, b: torch.Tensor, out: Path, n_points: int) -> dict:
    """Every file of :func:`write_pair_outputs` for the result ``res`` of the pair ``a``, ``b``, written into ``out``."""
    written: list[str] = []

    def save(name: str, write: Callable[[Path], None]) -> None:
        write(out / name)
        written.append(name)

    flow = res.flow[0].cpu().numpy()  # [2, H, W]
    save("flow.npy", lambda p: np.save(p, flow))
    save("flow.flo", lambda p: write_flo(p, flow))
    save("flow.png", lambda p: Image.fromarray(with_flow_key(flow_to_color(flow))).save(p))  # colour key in the corner
    save("confidence.npy", lambda p: np.save(p, res.confidence[0].float().cpu().numpy()))
    save("visible.npy", lambda p: np.save(p, res.visible[0].cpu().numpy()))
    a8, b8 = _to_uint8(a[0]), _to_uint8(b[0])  # [H, W, 3]
    warped = np.empty_like(a8)  # filled in blocks of rows: bounded memory for huge inputs
    for r, block in warp_blocks(b[:1], res.flow[:1].cpu(), BLOCK_ROWS):
        warped[r:r + block.shape[2]] = _to_uint8(block[0].clamp_(0, 1))
    save("warped.png", lambda p: Image.fromarray(warped).save(p))
    pts = grid_points(*a8.shape[:2], max(1, round(n_points ** 0.5))).astype(np.float32)  # about n_points
    m = model.match_from(res, pts)  # the matches of the same pass, no second run
    conf = m.confidence.numpy()
    save("matches.png", lambda p: Image.fromarray(draw_matches(a8, b8, pts, m.points.numpy(), confidence=conf)).save(p))
    summary = {
        "model": model.name,
        "size": list(a8.shape[:2]),
        "working_size": list(res.working_size),  # the network's
        "refine_size": None if res.refine_size is None else list(res.refine_size),
        "bf16": getattr(model, "bf16", False),  # what ran in bfloat16 (doduo.precision.BF16_MODES), False = nothing
        "mean_flow_xy": [float(flow[0].mean()), float(flow[1].mean())],
        "confidence": confidence_summary(res),
        "files": sorted(written + ["summary.json"]),
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    return summary


def confidence_summary(res) -> dict:
    """The distribution of a result's per-pixel confidence and visibility, for ``summary.json``."""
    c = res.confidence[0].float().flatten()
    q = torch.quantile(c[torch.randperm(len(c), generator=torch.Generator().manual_seed(0))[:1 << 20]].cpu(),
                       torch.tensor([0.1, 0.25, 0.5, 0.75, 0.9]))  # (quantile needs at most 16M values)
    return {"tolerance_px": res.tolerance_px, "mean": float(c.mean()),
            "quantiles": {k: round(float(v), 4) for k, v in zip(("p10", "p25", "p50", "p75", "p90"), q)},
            "share_at_least_0.9": float((c >= 0.9).float().mean()), "share_below_0.5": float((c < 0.5).float().mean()),
            "share_visible": float(res.visible[0].float().mean())}


def _to_uint8(image: torch.Tensor) -> np.ndarray:
    """[3, H, W] float in [0, 1] -> uint8 [H, W, 3] (x 255, rounded half to even, as numpy), in blocks of rows."""
    out = np.empty(tuple(image.shape[1:]) + (3,), np.uint8)
    for r in range(0, image.shape[1], BLOCK_ROWS):
        out[r:r + BLOCK_ROWS] = (image[:, r:r + BLOCK_ROWS] * 255).round_().to(torch.uint8).permute(1, 2, 0).numpy()
    return out

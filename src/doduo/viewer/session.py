"""A viewer session: one inspected pair with its overlays, encoded assets and page metadata.

Built once (the only inference); the HTTP server and the static page both read from it.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from ..interface import CorrespondenceModel
from ..io import ImageLike
from .inspect import PairInspection, inspect_pair
from .layers import Layers, data_url, encode, make_layers
from .query import PointQuery

# asset name -> (URL path on the server, which image, format)
ASSETS = {
    "src": ("image/src.png", "png"),
    "dst": ("image/dst.png", "png"),
    "flow": ("layer/flow.png", "png"),
    "warped": ("layer/warped.png", "png"),
    "fb": ("layer/fb.png", "png"),
    "confidence": ("layer/confidence.png", "png"),
}


@dataclass
class ViewerSession:
    """Cached inference and everything derived from it.

    Attributes:
        inspection: the model's results for the pair.
        layers: whole-image overlays.
        query: point-query engine over the cached grids.
        names: display names of the source and target images.
        inference_s: seconds the one inference took.
    """

    inspection: PairInspection
    layers: Layers
    query: PointQuery
    names: tuple[str, str]
    inference_s: float

    def image(self, name: str):
        """The [H, W, 3] uint8 array of an asset name (see ``ASSETS``)."""
        insp, lay = self.inspection, self.layers
        return {"src": insp.src, "dst": insp.dst, "flow": lay.flow, "warped": lay.warped, "fb": lay.fb,
                "confidence": lay.confidence}[name]

    def encoded_assets(self, fmt_photos: str = "png") -> dict[str, tuple[str, bytes]]:
        """Asset name -> (format, encoded bytes); ``fmt_photos`` applies to src, dst, warped and flow."""
        out = {}
        for name, (_, fmt) in ASSETS.items():
            f = fmt_photos if name in ("src", "dst", "warped", "flow") else fmt
            out[name] = (f, encode(self.image(name), f))
        return out

    def meta(self, urls: dict[str, str]) -> dict:
        """Page metadata; ``urls`` maps asset names to URLs (server paths or data URLs)."""
        insp = self.inspection
        h, w = insp.grid
        cands = insp.candidates
        return {
            "model": insp.model,
            "names": {"src": self.names[0], "dst": self.names[1]},
            "size": list(insp.size),
            "working_size": list(insp.working_size),
            "grid": [h, w],
            "stride": list(insp.stride),
            "padding": insp.padding,
            "has_candidates": cands is not None,
            "mean_candidates": None if cands is None else round(len(cands.cells) / (h * w), 2),
            "flow_max": round(self.layers.flow_max, 3),
            "fb_max": round(self.layers.fb_max, 3),
            "inference_s": round(self.inference_s, 3),
            "images": {"src": urls["src"], "dst": urls["dst"]},
            "layers": {k: urls[k] for k in ("flow", "warped", "fb", "confidence")},
        }


def _name(x: ImageLike, default: str) -> str:
    return Path(x).name if isinstance(x, (str, Path)) else default


def build_session(model: CorrespondenceModel, src: ImageLike, dst: ImageLike,
                  names: Optional[tuple[str, str]] = None) -> ViewerSession:
    """Run the model once on the pair and prepare everything the viewer serves.

    Args:
        model: any correspondence model (see :func:`doduo.viewer.inspect.inspect_pair`).
        src, dst: the image pair (same size).
        names: display names (default: file names, or "source"/"target").
    """
    t0 = time.perf_counter()
    insp = inspect_pair(model, src, dst)
    elapsed = time.perf_counter() - t0
    names = names or (_name(src, "source"), _name(dst, "target"))
    return ViewerSession(inspection=insp, layers=make_layers(insp), query=PointQuery(insp), names=names,
                         inference_s=elapsed)


def data_urls(session: ViewerSession, fmt_photos: str = "jpeg") -> dict[str, str]:
    """Asset name -> data URL (for the self-contained page)."""
    return {k: data_url(b, f) for k, (f, b) in session.encoded_assets(fmt_photos).items()}

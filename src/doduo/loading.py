"""`doduo.load`: registry names or weight files -> a ready model."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from .interface import DEFAULT_MAX_PIXELS, CorrespondenceModel
from .registry import DEFAULT_MODEL, MODELS, UnknownNameError, build, list_models


def load_model(name_or_path: Optional[str] = None, device: str = "cpu", **options) -> CorrespondenceModel:
    """See :func:`doduo.load`."""
    if name_or_path is None:
        name_or_path = DEFAULT_MODEL
    options.setdefault("max_pixels", DEFAULT_MAX_PIXELS)  # the pixel budget; max_pixels=None or 0 lifts it
    if str(name_or_path) in MODELS:
        model = build(str(name_or_path), device=device, **options)
    elif Path(name_or_path).exists():
        from .pretrained import model_from_file

        model = model_from_file(name_or_path, device=device, **options)
    else:
        raise UnknownNameError(f"{name_or_path!r} is neither a model name ({', '.join(list_models())}) nor an existing file")
    return model

"""doduo: dense visual correspondence from unsupervised semantic-aware flow.

>>> import doduo
>>> model = doduo.load()                      # the project's default model, offline
>>> flow = model.flow("a.png", "b.png")      # [1, 2, H, W], (x, y) pixels, target = source + flow
"""
from __future__ import annotations

__version__ = "0.1.0"

from .interface import CorrespondenceModel
from .results import FlowResult, MatchResult
from .registry import DEFAULT_MODEL, UnknownNameError


def list_models(pattern: "str | None" = None) -> list:
    """Names accepted by :func:`load`, sorted (``pattern``: an ``fnmatch`` filter); see :mod:`doduo.hub`."""
    from .hub import list_models as names

    return names(pattern)


def load(name_or_path: "str | None" = None, device: str = "cpu", **options) -> CorrespondenceModel:
    """Load a model by registry name or from a checkpoint file, ready for inference (eval mode).

    Args:
        name_or_path: a name from :func:`list_models` (None = the default model), or a path to an
            official checkpoint (torch file with ``state_dict``), a bare state dict, or a
            ``.safetensors`` file written by ``doduo train`` (see :mod:`doduo.weights`).
        device: torch device string.
        **options: model options, e.g. ``resolution=(256, 256)``, ``bf16=False`` (float32 throughout; the modes:
            :data:`doduo.precision.BF16_MODES`; the refined ``doduo`` runs ``"auto"``, its CNN encoder and
            transformer in bfloat16 where the device has it natively, ``doduo.pretrained.DEFAULT_PRECISION``), ``max_side=512``,
            ``max_pixels=N`` (the pixel budget, default :data:`doduo.sizing.DEFAULT_MAX_PIXELS`: larger
            inputs are downscaled with a :class:`doduo.sizing.PixelBudgetWarning`; None lifts it),
            ``refine="dis"`` or ``refine=None`` (pixel-precise refinement of the flow by OpenCV DIS started
            from the model's flow, :mod:`doduo.refine`; the default is the name's own: ``"dis"`` for
            ``doduo``, None for the other names and for weight files; None = the network's own flow),
            ``prior_stride=8|16`` (Doduo networks: input pixels per semantic-prior token),
            ``test_rotations=N`` (the target also tried turned by every 360/N degrees, the most confident answer
            kept: :mod:`doduo.rotations`; up to N times the cost), ``rotation_gate=C`` (the turns tried only for
            an image whose plain mean confidence is below C) and ``rotation_margin=M`` (a turned answer kept only
            when more confident by more than M); the default ``doduo`` (refined) uses
            ``doduo.pretrained.DEFAULT_ROTATIONS``, chosen by the selection rule (docs/training.md);
            ``test_rotations=1`` turns them off.
            ``max_side`` and ``resolution`` set the *network's* working size; a refined model's flow is
            refined and returned at the input size (``model.working_size(h, w)``: the network's,
            ``model.refine_size(h, w)``: the refinement's). When the name's refinement runs, the name's
            ``refined_options`` (``doduo``: its network size, chosen by the selection rule, docs/training.md, and its precision)
            apply unless given here.
    """
    from .loading import load_model

    return load_model(name_or_path, device=device, **options)


__all__ = ["load", "list_models", "DEFAULT_MODEL", "UnknownNameError", "CorrespondenceModel", "FlowResult", "MatchResult", "__version__"]

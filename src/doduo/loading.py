"""`doduo.load`: registry names or weight files -> a ready model."""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from .confidence import shipped_calibration
from .interface import CorrespondenceModel
from .sizing import DEFAULT_MAX_PIXELS
from .refine import add_refinement, make_refiner
from .rotations import check_gate, rotation_angles
from .hub import DEFAULT_MODEL, MODELS, UnknownNameError, build, get_spec, list_models

_NAME_DEFAULT = object()  # ``refine`` not given: the registered name's default


# options of the model rather than of its builder: the test-time rotations (doduo.rotations), with their defaults
ROTATION_OPTIONS = {"test_rotations": 1, "rotation_gate": None, "rotation_margin": 0.0}


def load_model(name_or_path: Optional[str] = None, device: str = "cpu", refine=_NAME_DEFAULT, **options) -> CorrespondenceModel:
    """See :func:`doduo.load`."""
    if name_or_path is None:
        name_or_path = DEFAULT_MODEL
    options.setdefault("max_pixels", DEFAULT_MAX_PIXELS)  # the pixel budget; max_pixels=None or 0 lifts it
    registered = str(name_or_path) in MODELS
    if not registered and not Path(name_or_path).exists():
        raise UnknownNameError(f"{name_or_path!r} is neither a model name ({', '.join(list_models())}) nor an existing file")
    spec = get_spec(str(name_or_path)) if registered else None
    if refine is _NAME_DEFAULT:  # a name's own default; weights files: none
        refine = spec.refine if spec is not None else None
    refiner = make_refiner(refine)  # an unknown value fails before the model is built
    if spec is not None and refiner is not None:  # the network's own working size under refinement (the caller's wins)
        for key, value in spec.refined_options.items():
            options.setdefault(key, value)
    rotations = {key: options.pop(key, default) for key, default in ROTATION_OPTIONS.items()}
    rotation_angles(rotations["test_rotations"])  # bad values fail before the model is built
    check_gate(rotations["rotation_gate"], rotations["rotation_margin"])
    if registered:
        model = build(str(name_or_path), device=device, **options)
    else:
        from .pretrained import model_from_file

        model = model_from_file(name_or_path, device=device, **options)
    if refiner is not None:
        add_refinement(model, refine)
    for key, value in rotations.items():
        setattr(model, key, value)
    if registered:  # the confidence's calibration fitted for this model (weights files: the generic one)
        model.calibration = shipped_calibration(model.name)
    return model


def load_as_default(weights: "str | Path", device: str = "cpu") -> CorrespondenceModel:
    """A weights file loaded the way ``doduo.load()`` ships its own network: refined by DIS at the default's
    working size (``doduo.pretrained.DEFAULT_NETWORK_SIZE``) and precision (``DEFAULT_PRECISION``), with its test-time rotations
    (``DEFAULT_ROTATIONS``) and the shipped default's confidence calibration, which the rotation gate reads. For
    comparing candidate weights with the shipped ones on equal terms (a plain ``load_model(path, ...)`` gives a
    weights file the generic calibration)."""
    from .pretrained import DEFAULT_NETWORK_SIZE, DEFAULT_PRECISION, DEFAULT_ROTATIONS

    model = load_model(str(weights), device=device, refine="dis", **DEFAULT_NETWORK_SIZE, **DEFAULT_PRECISION,
                       **DEFAULT_ROTATIONS)
    model.calibration = shipped_calibration(f"{DEFAULT_MODEL}+dis")
    return model

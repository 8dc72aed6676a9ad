"""Named models (and, with the same :class:`Registry`, backbones): one registry pattern.

A builder registers its name with a decorator where it is defined::

    @register_model("zero", "Zero flow (every pixel stays put)")
    class ZeroFlow(CorrespondenceModel): ...

A model builder is called as ``builder(device=..., **options)`` and returns a
:class:`doduo.interface.CorrespondenceModel`. This module knows no entries and imports none: the
entries register themselves, and :mod:`doduo.hub` imports the built-in ones and answers lookups
(``list_models``, ``get_spec``, ``build``, ``downloadable``); ``import doduo`` imports neither. Where a spec's weights come from is a structured
source of :mod:`doduo.weights.sources`, which describes, locates and (only when asked) downloads them.
"""
from __future__ import annotations

import fnmatch
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Callable, Generic, Iterator, Optional, TypeVar

if TYPE_CHECKING:  # imported when the first spec is made, so that `import doduo` stays cheap
    from .weights.sources import PathLike, WeightSource


class UnknownNameError(KeyError, ValueError):
    """A name that no registry holds; the message names the choices (a KeyError and a ValueError)."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


def _no_weights() -> "WeightSource":
    """The default source of a spec: nothing to load."""
    from .weights.sources import NoWeights

    return NoWeights()


@dataclass(frozen=True)
class Spec:
    """What a registered name means: its builder, a description, its weights and their licence."""

    name: str
    builder: Callable
    description: str
    weights: WeightSource = field(default_factory=_no_weights)
    license: str = ""

    def describe_weights(self) -> str:
        """Where the weights come from, in one line."""
        return self.weights.describe(self.name)

    def locate(self, cache: Optional[PathLike] = None) -> Optional[Path]:
        """The local weights file, or None (no weights, or not there yet)."""
        return self.weights.locate(cache)

    def download(self, cache: Optional[PathLike] = None) -> Path:
        """Fetch the weights from their online source into the cache (explicit; needs network)."""
        if not self.weights.online:
            raise ValueError(f"{self.name} has no online source; its weights come from: {self.describe_weights()}")
        return self.weights.download(cache)


S = TypeVar("S", bound=Spec)


class Registry(Generic[S]):
    """Names -> specs of one kind, filled by :meth:`add` decorators.

    Args:
        kind: what the names are (``"model"``, ``"backbone"``), for errors.
        spec_type: the :class:`Spec` subclass that :meth:`add` makes.
        populate: imports the modules whose decorators fill the registry (called before each lookup).
        hint: appended to the unknown-name error (e.g. what else is accepted).
    """

    def __init__(self, kind: str, spec_type: type[S], populate: Optional[Callable[[], None]] = None, hint: str = ""):
        self.kind, self.spec_type, self._populate, self.hint = kind, spec_type, populate, hint
        self._specs: dict[str, S] = {}

    def register(self, spec: S) -> S:
        """Add ``spec``; a second, different builder under the same name is an error."""
        old = self._specs.get(spec.name)
        if old is not None and _qualname(old.builder) != _qualname(spec.builder):
            raise ValueError(f"{self.kind} {spec.name!r} is registered twice ({_qualname(old.builder)}, "
                             f"{_qualname(spec.builder)}); rename one")
        self._specs[spec.name] = spec
        return spec

    def add(self, name: str, description: str, **fields) -> Callable[[Callable], Callable]:
        """Decorator registering the decorated builder as ``name`` (``fields``: further spec fields)."""

        def decorator(builder: Callable) -> Callable:
            self.register(self.spec_type(name=name, builder=builder, description=description, **fields))
            return builder

        return decorator

    def _all(self) -> dict[str, S]:
        if self._populate is not None:
            self._populate()
        return self._specs

    def names(self, pattern: Optional[str] = None) -> list[str]:
        """Registered names, sorted; with ``pattern`` only those matching it (``fnmatch``, e.g. ``"dino*"``)."""
        names = sorted(self._all())
        return names if pattern is None else [n for n in names if fnmatch.fnmatchcase(n, pattern)]

    def get(self, name: str) -> S:
        """The spec of ``name``; :class:`UnknownNameError` naming the choices otherwise."""
        specs = self._all()
        if name not in specs:
            raise UnknownNameError(f"unknown {self.kind} {name!r}; choose one of {', '.join(self.names())}{self.hint}")
        return specs[name]

    def __contains__(self, name: object) -> bool:
        return name in self._all()

    def __iter__(self) -> Iterator[S]:
        return iter([self._all()[n] for n in self.names()])


def _qualname(obj: Callable) -> str:
    return f"{getattr(obj, '__module__', '?')}.{getattr(obj, '__qualname__', repr(obj))}"


@dataclass(frozen=True)
class ModelSpec(Spec):
    """A model name: ``builder(device=..., **{**options, **user options})``.

    Attributes:
        options: builder options this name fixes (e.g. which backbone).
        prior: the backbone whose weights the model also needs (named in listings), if any.
        refine: the refinement :func:`doduo.load` applies by default (:mod:`doduo.refine`), if any.
        refined_options: options that apply when a refinement stage runs, unless the caller sets them:
            the network's own working size (``max_side``, ``prior_stride``: the refinement makes the flow
            pixel-precise at the output size), its precision (``bf16``) and the test-time rotations chosen for the refined model
            (``test_rotations``, ``rotation_gate``, ``rotation_margin``, which :func:`doduo.load` sets on the model).
    """

    options: dict = field(default_factory=dict)
    prior: Optional[str] = None
    refine: Optional[str] = None
    refined_options: dict = field(default_factory=dict)

    def describe_weights(self) -> str:
        """Where the weights come from, in one line (the prior named; :func:`doduo.hub.describe_weights` adds
        where the prior's own weights come from)."""
        text = self.weights.describe(self.name)
        return text if self.prior is None else f"{text} (+ the {self.prior} prior)"

    def build(self, device: str = "cpu", **options):
        """Instantiate the model."""
        return self.builder(device=device, **{**self.options, **options})


MODELS: Registry[ModelSpec] = Registry("model", ModelSpec, hint=" or pass a checkpoint path")  # filled by the entries
DEFAULT_MODEL = "doduo"


def register_model(name: str, description: str, **fields) -> Callable[[Callable], Callable]:
    """Decorator: register a model builder as ``name`` (``fields``: ``weights``, ``license``, ``options``, ``prior``,
    ``refine``, ``refined_options``)."""
    return MODELS.add(name, description, **fields)

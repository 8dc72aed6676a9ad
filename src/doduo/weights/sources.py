"""Where weights come from: structured sources that describe, locate and (only when asked) download them.

A registry spec (:mod:`doduo.registry`) names one of these as its ``weights``:
:class:`NoWeights`, :class:`BundledFile` (inside the package), :class:`CacheFile` (in the cache
folder, fetched from a :class:`HubSource`) or :class:`UrlSource`. Nothing here touches the network
except ``download``, which a user calls explicitly (``doduo download NAME``).
"""
from __future__ import annotations

import os
import shutil
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Callable, Optional, Protocol, Union

from ..atomic import atomic_write

PathLike = Union[str, os.PathLike]
Check = Callable[[Path], None]  # checks a downloaded file before it replaces anything; raises if unfit


class MissingWeightsError(FileNotFoundError):
    """A spec's weights are not available locally; the message says how to get them."""


def cache_dir(path: Optional[PathLike] = None) -> Path:
    """The doduo cache folder: ``path`` if given, else ``$DODUO_CACHE``, else ``~/.cache/doduo``."""
    if path is not None:
        return Path(path)
    env = os.environ.get("DODUO_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "doduo"


class WeightSource(Protocol):
    """Where a spec's weights come from."""

    online: bool  # True when download() can fetch them

    def describe(self, name: str = "NAME") -> str:
        """One line for listings (``doduo models``); ``name``: the registry name it belongs to."""

    def locate(self, cache: Optional[PathLike] = None) -> Optional[Path]:
        """The local weights file, or None when it is not there."""

    def download(self, cache: Optional[PathLike] = None) -> Path:
        """Fetch the weights into the cache (network); returns the file."""


@dataclass(frozen=True)
class NoWeights:
    """Nothing to load (a classical method)."""

    online = False

    def describe(self, name: str = "NAME") -> str:
        return "none"

    def locate(self, cache: Optional[PathLike] = None) -> Optional[Path]:
        return None

    def download(self, cache: Optional[PathLike] = None) -> Path:
        raise ValueError("this method has no weights to download")


@dataclass(frozen=True)
class BundledFile:
    """A file shipped inside the package (``doduo/weights/<filename>``)."""

    filename: str
    package: str = "doduo.weights"
    online = False

    def path(self) -> Path:
        """Where the file is in this installation (it may be missing from a broken one)."""
        return Path(str(resources.files(self.package) / self.filename))

    def describe(self, name: str = "NAME") -> str:
        return f"bundled: {self.package.replace('.', '/')}/{self.filename}"

    def locate(self, cache: Optional[PathLike] = None) -> Optional[Path]:
        path = self.path()
        return path if path.is_file() else None

    def download(self, cache: Optional[PathLike] = None) -> Path:
        raise ValueError(f"{self.filename} ships inside the package; nothing to download (reinstall doduo if it is missing)")


@dataclass(frozen=True)
class HubSource:
    """A Hugging Face hub repository; its weights are the first (sorted) file with one of ``suffixes``."""

    repo: str
    patterns: tuple[str, ...] = ("*.safetensors", "*.bin", "*.pth", "*.ckpt", "*.json")
    suffixes: tuple[str, ...] = (".safetensors", ".bin", ".pth", ".ckpt")

    def fetch(self) -> Path:
        """Download the repository's matching files (huggingface_hub cache) and return the weight file."""
        try:
            from huggingface_hub import snapshot_download
        except ImportError as exc:
            raise RuntimeError("downloading needs huggingface_hub: pip install huggingface_hub") from exc
        folder = Path(snapshot_download(self.repo, allow_patterns=list(self.patterns)))
        files = sorted(p for p in folder.rglob("*") if p.suffix in self.suffixes)
        if not files:
            raise RuntimeError(f"no weight file found in hf://{self.repo} (looked for {'/'.join(self.suffixes)})")
        return files[0]


@dataclass(frozen=True)
class CacheFile:
    """A file in the cache folder under one of ``names`` (the first present wins), fetched from ``hub``
    (``check``: tests a fetched file before it replaces an old one)."""

    names: tuple[str, ...]
    hub: Optional[HubSource] = None
    check: Optional[Check] = field(default=None, compare=False)

    @property
    def online(self) -> bool:
        return self.hub is not None

    def describe(self, name: str = "NAME") -> str:
        text = f"local file / $DODUO_CACHE/{self.names[0]}"
        return text + (f"; `doduo download {name}` fetches hf://{self.hub.repo}" if self.hub is not None else "")

    def locate(self, cache: Optional[PathLike] = None) -> Optional[Path]:
        root = cache_dir(cache)
        return next((root / n for n in self.names if (root / n).is_file()), None)

    def download(self, cache: Optional[PathLike] = None) -> Path:
        """Fetch from the hub into the cache: a safetensors file keeps its format, any torch file is ``names[0]``."""
        if self.hub is None:
            raise ValueError(f"{self.names[0]} has no online source")
        src = self.hub.fetch()
        name = self.names[0]
        if src.suffix == ".safetensors":
            name = next((n for n in self.names if n.endswith(".safetensors")), name)
        with atomic_write(cache_dir(cache) / name) as tmp:
            shutil.copyfile(src, tmp)
            if self.check is not None:
                self.check(tmp)
        return cache_dir(cache) / name


@dataclass(frozen=True)
class UrlSource:
    """A file fetched from ``url`` into the cache as ``cache_file`` (``local_name``: the upstream file name;
    ``check``: tests a fetched file before it replaces an old one)."""

    url: str
    cache_file: str
    local_name: str = ""
    check: Optional[Check] = field(default=None, compare=False)
    online = True

    def describe(self, name: str = "NAME") -> str:
        local = f"local file {self.local_name} or " if self.local_name else ""
        return f"{local}$DODUO_CACHE/{self.cache_file}; `doduo download {name}` fetches {self.url}"

    def locate(self, cache: Optional[PathLike] = None) -> Optional[Path]:
        path = cache_dir(cache) / self.cache_file
        return path if path.is_file() else None

    def download(self, cache: Optional[PathLike] = None) -> Path:
        """Stream ``url`` into the cache; ``check`` tests the file before it replaces an old one."""
        import urllib.request

        dest = cache_dir(cache) / self.cache_file
        with atomic_write(dest) as tmp:
            with open(tmp, "wb") as out, urllib.request.urlopen(self.url, timeout=60) as resp:  # noqa: S310
                while chunk := resp.read(1 << 20):
                    out.write(chunk)
            if self.check is not None:
                self.check(tmp)
        return dest

"""Whether bfloat16 is native on a device, for doduo's bf16 options (training ``amp``, ``prior_bf16``, ``bf16=``).

On x86 CPUs without AVX512-BF16 or AMX, PyTorch runs bfloat16 matrix products through a scalar
reference kernel: measured on an AVX2-only AMD EPYC (torch 2.13.0, 1 thread), the prior of a
128x128 pair took 2.98 s in bf16 against 0.45 s in float32, and a training step of the default
config about 100 s against a few seconds. doduo's automatic choices therefore use bf16 only where it
is native, and an explicit request on such a CPU gets a warning.
"""
from __future__ import annotations

import platform

import torch

X86 = ("x86_64", "amd64", "i386", "i686")


def _x86_bf16_support(dev: torch.device) -> "list[bool]":
    """On an x86 CPU, what torch reports of AVX512-BF16 and AMX (the checks this torch has; [] when it has none);
    [] for other devices and architectures (nothing known)."""
    if dev.type != "cpu" or platform.machine().lower() not in X86:
        return []
    checks = [getattr(torch.cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
    return [bool(c()) for c in checks if callable(c)]


def emulated_bf16(device: "str | torch.device") -> bool:
    """True when bfloat16 matmuls on ``device`` are known to be emulated (slow): an x86 CPU without
    AVX512-BF16 and AMX. False for CUDA, other architectures and other devices (not known to be slow)."""
    support = _x86_bf16_support(torch.device(device))
    return bool(support) and not any(support)


def emulated_bf16_notice(what: str) -> str:
    """The one-line notice for ``what`` (an option) asking for bf16 on a CPU that emulates it."""
    return (f"{what}: this CPU has no native bfloat16 (AVX512-BF16 or AMX), so bf16 runs several times slower "
            "than float32 here")


def native_bf16(device: "str | torch.device") -> bool:
    """True when bfloat16 matmuls on ``device`` are known to run natively (fast): an x86 CPU with AVX512-BF16 or
    AMX, or a CUDA device that supports bf16. False elsewhere, including CPUs not known either way (``"auto"``
    precision then keeps float32)."""
    dev = torch.device(device)
    if dev.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    return any(_x86_bf16_support(dev))


# the ``bf16`` modes of a Doduo model: what runs under bfloat16 autocast (the rest in float32)
BF16_MODES = {
    False: "nothing (float32 throughout)",
    "prior": "the frozen semantic prior (also True)",
    "features": "the CNN encoder and the feature transformer (the prior, the matching and the upsampler stay float32)",
    "all": "everything autocast covers",
    "auto": "'features' where bf16 is native on the device (native_bf16), else nothing",
}


def resolve_bf16(mode: "bool | str", device: "str | torch.device") -> "bool | str":
    """The bf16 mode that runs on ``device``: ``True`` as ``"prior"``, ``"auto"`` as ``"features"`` or False
    (:func:`native_bf16`), other modes unchanged; a ValueError names the accepted ones."""
    if mode is True:
        return "prior"
    if mode is not False and mode not in BF16_MODES:
        raise ValueError(f"bf16 must be one of False, True, {', '.join(repr(m) for m in BF16_MODES if m)}, got {mode!r}")
    if mode == "auto":
        return "features" if native_bf16(device) else False
    return mode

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


def emulated_bf16(device: "str | torch.device") -> bool:
    """True when bfloat16 matmuls on ``device`` are known to be emulated (slow): an x86 CPU without
    AVX512-BF16 and AMX. False for CUDA, other architectures and other devices (not known to be slow)."""
    dev = torch.device(device)
    if dev.type != "cpu" or platform.machine().lower() not in X86:
        return False
    checks = [getattr(torch.cpu, name, None) for name in ("_is_avx512_bf16_supported", "_is_amx_tile_supported")]
    known = [c for c in checks if callable(c)]
    return bool(known) and not any(bool(c()) for c in known)


def emulated_bf16_notice(what: str) -> str:
    """The one-line notice for ``what`` (an option) asking for bf16 on a CPU that emulates it."""
    return (f"{what}: this CPU has no native bfloat16 (AVX512-BF16 or AMX), so bf16 runs several times slower "
            "than float32 here")

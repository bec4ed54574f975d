"""Where the Q-networks run: the device, the CPU's bf16 features, and what ``auto`` picks.

Probes (:func:`cpu_probes`): torch's own CPU dispatch probes (``torch.cpu._is_amx_tile_supported``,
``torch.cpu._is_avx512_bf16_supported``, ...), which are what oneDNN's bf16 kernels key on; where
a torch build lacks one, the flag is read from ``/proc/cpuinfo`` instead (Linux).

``model.precision: auto`` and ``model.channels_last: auto`` follow a probe and a rule, not a
timing taken at start-up: a timing on a shared CPU varies with the load and would make two runs
of the same seed on the same machine train in different precisions. The rule follows
DenseNet-121 timings per CPU kind (docs/PERFORMANCE_NOTES.md, "Network precision and layout"):
on CUDA, bf16 where the GPU supports it and channels-last; on a CPU with native bf16 (AMX
tiles or AVX-512 BF16), bf16 autocast and channels-last; on any other CPU, fp32 and NCHW (no
channels-last figure without native bf16 was measured to win once the per-image normalisation
is counted). ``pushgrasp-bench suite=learning`` times every variant on the machine at hand and
says whether the automatic choice was the fastest.
"""

from __future__ import annotations

import functools
import os
import platform
from dataclasses import dataclass

import torch

CPUINFO = "/proc/cpuinfo"


def cpu_flags(path: str = CPUINFO) -> frozenset[str]:
    """The feature flags of the first processor in ``/proc/cpuinfo`` (empty where there is none)."""
    try:
        with open(path) as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() in ("flags", "Features"):
                    return frozenset(value.split())
    except OSError:
        pass
    return frozenset()


def cpu_model(path: str = CPUINFO) -> str:
    """The CPU's model name (``/proc/cpuinfo``, else ``platform.processor()``)."""
    try:
        with open(path) as f:
            for line in f:
                key, _, value = line.partition(":")
                if key.strip() == "model name":
                    return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


@dataclass(frozen=True)
class CpuProbes:
    """What this CPU offers the networks."""

    model: str
    cores: int
    amx_tile: bool  # Intel AMX tiles (bf16 matrix units)
    avx512_bf16: bool  # AVX-512 BF16 dot products
    avx512: bool
    avx2: bool

    @property
    def native_bf16(self) -> bool:
        """True where bf16 matrix products run natively (AMX tiles or AVX-512 BF16)."""
        return self.amx_tile or self.avx512_bf16

    def summary(self) -> str:
        yes = {True: "yes", False: "no"}
        return (f"{self.model} ({self.cores} CPUs): amx_tile {yes[self.amx_tile]}, avx512_bf16 "
                f"{yes[self.avx512_bf16]}, avx512 {yes[self.avx512]}, avx2 {yes[self.avx2]}")


def _probe(name: str, flag: str, flags: frozenset[str]) -> bool:
    fn = getattr(torch.cpu, name, None)
    if callable(fn):
        return bool(fn())
    return flag in flags


@functools.lru_cache(maxsize=1)
def cpu_probes() -> CpuProbes:
    """Probe this CPU once (torch's dispatch probes; ``/proc/cpuinfo`` where torch has none)."""
    flags = cpu_flags()
    return CpuProbes(
        model=cpu_model(), cores=os.cpu_count() or 1,
        amx_tile=_probe("_is_amx_tile_supported", "amx_tile", flags),
        avx512_bf16=_probe("_is_avx512_bf16_supported", "avx512_bf16", flags),
        avx512=_probe("_is_avx512_supported", "avx512f", flags),
        avx2=_probe("_is_avx2_supported", "avx2", flags))


def cpu_has_native_bf16() -> bool:
    """True if this CPU runs bf16 matrix products natively (AMX tiles or AVX-512 BF16)."""
    return cpu_probes().native_bf16


def resolve_device(name: str) -> torch.device:
    """``auto`` -> CUDA when available, else CPU."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("model.device=cuda but no CUDA device is available; use device=auto or "
                         "device=cpu")
    return torch.device(name)


def resolve_precision(name: str, device: torch.device) -> torch.dtype | None:
    """Autocast dtype for ``precision`` (None = fp32); ``auto``: the rule of the module doc."""
    if name == "fp32":
        return None
    if name == "bf16":
        return torch.bfloat16
    if device.type == "cuda":
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else None
    return torch.bfloat16 if cpu_has_native_bf16() else None


def resolve_channels_last(name: str, device: torch.device, precision: str = "auto",
                          trunk: str = "densenet121") -> bool:
    """``auto`` -> channels-last on CUDA, and on a CPU for the DenseNet-121 trunk where
    ``precision`` resolves to bf16 with native bf16 (the rule of the module doc); NCHW
    elsewhere."""
    if name != "auto":
        return name == "on"
    if device.type == "cuda":
        return True
    return trunk == "densenet121" and resolve_precision(precision, device) is not None and \
        cpu_has_native_bf16()


def describe(device: torch.device, amp_dtype: torch.dtype | None, channels_last: bool) -> str:
    """One line for start-up: device (the CPU's probes), precision and layout."""
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else cpu_probes().summary()
    prec = "fp32" if amp_dtype is None else str(amp_dtype).replace("torch.bfloat16", "bf16")
    return (f"networks on {device.type} [{where}]: precision {prec}, channels-last "
            f"{'on' if channels_last else 'off'}")

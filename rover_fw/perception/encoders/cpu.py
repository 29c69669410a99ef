"""The CPU's features that decide which encoder variant is fast (and correct) on it.

int8 kernels differ by instruction set: VNNI and AMX sum u8 x s8 products in 32 bits,
AVX2 alone in saturating 16-bit pairs (which costs full 8-bit weights their agreement);
bf16 needs AVX512-BF16 or AMX. The features also key the cached ``auto`` choice, so a
checkout moved to another machine measures again.
"""

from __future__ import annotations

import os
import platform
from dataclasses import dataclass
from functools import cache
from pathlib import Path

#: the /proc/cpuinfo flags that matter to the encoders (x86 and ARM names)
FEATURES = (
    "avx2",
    "fma",
    "avx512f",
    "avx_vnni",
    "avx512_vnni",
    "avx512_bf16",
    "avx512_fp16",
    "amx_bf16",
    "amx_int8",
    "asimddp",
    "i8mm",
    "bf16",
)


@dataclass(frozen=True)
class CpuInfo:
    model: str
    cores: int  # cores this process may run on
    features: tuple[str, ...]  # the FEATURES present, in that order

    @property
    def int8_dot(self) -> str:
        """The widest int8 dot-product instructions, as the docs and reports name them."""
        for flag, name in (
            ("amx_int8", "AMX-INT8"),
            ("avx512_vnni", "AVX512-VNNI"),
            ("avx_vnni", "AVX-VNNI"),
            ("i8mm", "ARM I8MM"),
            ("asimddp", "ARM dot product"),
        ):
            if flag in self.features:
                return name
        return "none (AVX2 pairs saturate at 16 bits)" if "avx2" in self.features else "none"

    def describe(self) -> str:
        feats = " ".join(self.features) or "none of interest"
        return f"{self.model}, {self.cores} cores; int8 dot: {self.int8_dot}; flags: {feats}"


def parse_cpuinfo(text: str) -> tuple[str, set[str]]:
    """Model name and flag set from /proc/cpuinfo text (x86 ``flags``, ARM ``Features``)."""
    model, flags = "", set()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip().lower()
        if key in ("model name", "cpu model", "hardware") and not model:
            model = value.strip()
        elif key in ("flags", "features") and not flags:
            flags = set(value.split())
    return model, flags


@cache
def cpu_info(cpuinfo: Path = Path("/proc/cpuinfo")) -> CpuInfo:
    """This machine's CPU (read once per process)."""
    try:
        model, flags = parse_cpuinfo(cpuinfo.read_text(encoding="utf-8", errors="replace"))
    except OSError:
        model, flags = "", set()
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return CpuInfo(
        model or platform.processor() or platform.machine(),
        int(cores or 1),
        tuple(f for f in FEATURES if f in flags),
    )

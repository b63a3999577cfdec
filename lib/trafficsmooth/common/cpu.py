"""The CPU this process runs on, as Linux describes it: vendor, model and vector instruction sets.

Its own module (issue 37) so that the records (:mod:`trafficsmooth.common.outputs`) and portable mode
(:mod:`trafficsmooth.common.portable`) both read it without importing each other.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path
from typing import Any

SIMD_FLAG_PREFIXES = ("sse", "ssse", "avx", "fma", "f16c", "amx")
"""The /proc/cpuinfo flags (and LLVM target features) that name vector instruction sets, recorded in full."""



def cpu_model(cpuinfo: str | os.PathLike = "/proc/cpuinfo") -> dict[str, Any]:
    """Vendor and model of the first CPU, whether it has AVX2, FMA and AVX-512F, and every vector instruction-set
    flag it lists (:data:`SIMD_FLAG_PREFIXES`, sorted) (Linux's /proc/cpuinfo; only the processor name
    elsewhere)."""
    try:
        text = Path(cpuinfo).read_text(errors="replace")
    except OSError:
        return {"vendor": "unknown", "model": platform.processor() or "unknown"}
    fields: dict[str, str] = {}
    for line in text.split("\n\n")[0].splitlines():
        key, _, value = line.partition(":")
        fields[key.strip()] = value.strip()
    flags = set(fields.get("flags", "").split())
    return {"vendor": fields.get("vendor_id", "unknown"), "model": fields.get("model name", "unknown"),
            "avx2": "avx2" in flags, "fma": "fma" in flags, "avx512f": "avx512f" in flags,
            "simd_flags": sorted(f for f in flags if f.startswith(SIMD_FLAG_PREFIXES))}

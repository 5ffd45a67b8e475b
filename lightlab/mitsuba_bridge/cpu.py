"""
The host CPU
============

The CPU features that Dr.Jit compiles Mitsuba's kernels for (and that numpy's SIMD loops choose
between): Mitsuba's machine-dependent thresholds depend on them, so every record of one carries
them (:mod:`lightlab.checks.stability`), and ``lightlab doctor`` prints them.

- :data:`CPU_FEATURES`, :func:`parse_cpuinfo`, :func:`cpu_features`, :func:`format_cpu_features`.
"""

from __future__ import annotations

import platform

__all__ = ["CPU_FEATURES", "CPUINFO", "parse_cpuinfo", "cpu_features", "format_cpu_features"]

CPU_FEATURES = ("avx2", "avx512f", "fma")
"""The /proc/cpuinfo flags recorded: the SIMD widths and fused multiply-add that Dr.Jit's kernels
(compiled for the host CPU) and numpy's SIMD loops choose between."""

CPUINFO = "/proc/cpuinfo"


def parse_cpuinfo(text: str) -> dict:
    """The model name and :data:`CPU_FEATURES` of a /proc/cpuinfo text (the first processor's).

    Returns ``{"model": str, "features": {flag: bool}, "source": "/proc/cpuinfo"}``, or, when the
    text has no ``flags`` line (not x86, or not Linux's format), every feature ``"unknown"`` and
    ``"reason"`` saying why.

    >>> info = parse_cpuinfo("processor : 0\\nmodel name : Example CPU\\nflags : fpu sse2 avx2 fma\\n")
    >>> info["model"], info["features"]
    ('Example CPU', {'avx2': True, 'avx512f': False, 'fma': True})
    >>> parse_cpuinfo("processor : 0\\n")["features"]["avx2"]
    'unknown'
    """
    model = None
    flags = None
    for line in text.splitlines():
        key, sep, value = line.partition(":")
        if not sep:
            continue
        key = key.strip()
        if key == "model name" and model is None:
            model = value.strip()
        elif key == "flags" and flags is None:
            flags = set(value.split())
    out: dict = {"model": model or platform.processor() or platform.machine() or "unknown", "source": CPUINFO}
    if flags is None:
        out["features"] = {name: "unknown" for name in CPU_FEATURES}
        out["reason"] = f"no 'flags' line in {CPUINFO}"
    else:
        out["features"] = {name: name in flags for name in CPU_FEATURES}
    return out


def cpu_features(path: str = CPUINFO) -> dict:
    """The CPU's model and :data:`CPU_FEATURES` (see :func:`parse_cpuinfo`), read from ``path``;
    never raises: where it cannot be read (not Linux), every feature is ``"unknown"`` with the reason."""
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            text = f.read()
    except OSError as exc:
        return {"model": platform.processor() or platform.machine() or "unknown", "source": path,
                "features": {name: "unknown" for name in CPU_FEATURES},
                "reason": f"cannot read {path}: {exc.strerror or exc}"}
    return parse_cpuinfo(text) | {"source": path}


def format_cpu_features(info: dict) -> str:
    """``avx2 yes, avx512f no, fma yes (what Dr.Jit compiles for)``, or the features unknown with the reason.

    >>> format_cpu_features({"features": {"avx2": True, "avx512f": False, "fma": True}})
    'avx2 yes, avx512f no, fma yes (Dr.Jit compiles its kernels for these)'
    >>> format_cpu_features({"features": {"avx2": "unknown"}, "reason": "no flags"})
    'avx2 unknown (no flags)'
    """
    feats = info.get("features") or {}
    text = ", ".join(f"{k} {'yes' if v is True else 'no' if v is False else 'unknown'}" for k, v in feats.items())
    if info.get("reason"):
        return f"{text or 'unknown'} ({info['reason']})"
    return f"{text} (Dr.Jit compiles its kernels for these)"

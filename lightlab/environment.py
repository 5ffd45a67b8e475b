"""
Environment
===========

What a validation run depends on, as ``lightlab doctor`` reports it and as every results file
records it: Python and package versions, the CPU, which Mitsuba variants are usable, the libLLVM
Dr.Jit loads and whether its LLVM backend really works.

- :class:`Environment`, :func:`inspect_environment`, :func:`format_environment`.
- :func:`cpu_features`, :func:`parse_cpuinfo`, :data:`CPU_FEATURES`: the instruction-set features
  of the CPU, which Dr.Jit compiles its LLVM kernels for (so Mitsuba's float32 results, and the
  thresholds the stability suite measures, may differ in their last bits between, say, an AVX2 and
  an AVX-512 machine).
"""

from __future__ import annotations

import os
import platform
import sys
from dataclasses import dataclass, field
from importlib import metadata

from lightlab import __version__
from lightlab.mitsuba_bridge.variants import (
    LLVM_FIX,
    probe_llvm,
    probe_mitsuba,
    preferred_variant,
    usable_variants,
)

__all__ = ["Environment", "inspect_environment", "format_environment", "format_cpu_features", "PACKAGES",
           "CPU_FEATURES", "cpu_features", "parse_cpuinfo"]

PACKAGES = ("numpy", "mitsuba", "drjit", "colour-science", "OpenEXR")
"""Distributions whose versions a run records."""


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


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


@dataclass(frozen=True)
class Environment:
    """The environment of a run (JSON-ready through :meth:`to_dict`)."""

    lightlab: str
    python: str
    platform: str
    cpu: str
    cpu_count: int
    packages: dict[str, str | None]
    mitsuba: dict
    llvm: dict
    usable_variants: list[str]
    preferred_variant: str | None
    ok: bool
    fix: str | None
    warnings: list[str] = field(default_factory=list)
    cpu_features: dict = field(default_factory=dict)
    """The CPU's model and instruction-set features (:func:`cpu_features`): ``cpu`` stays the model
    name (a string, as results files record it); this adds ``{"model", "features", "source"}``."""

    def to_dict(self) -> dict:
        """Plain JSON-ready fields."""
        return dict(self.__dict__)


def inspect_environment(use_cache: bool = True) -> Environment:
    """Collect the environment; Mitsuba and the LLVM backend are probed in subprocesses.

    Parameters
    ----------
    use_cache
        Use the cached LLVM probe answer when the machine's libLLVM has not changed.
    """
    mitsuba = probe_mitsuba()
    llvm = probe_llvm(use_cache=use_cache)
    usable = usable_variants(mitsuba, llvm)
    preferred = preferred_variant(usable)
    warnings: list[str] = []
    fix = None
    if mitsuba.version is None:
        fix = f"{mitsuba.message}; reinstall with 'make setup' (pip install -e '.[test]')"
    elif preferred is None:
        fix = "no Mitsuba variant is usable; " + LLVM_FIX
    elif not llvm.works:
        warnings.append(f"{llvm.message}; falling back to {preferred}. Fix: {LLVM_FIX}")
        fix = LLVM_FIX
    return Environment(
        lightlab=__version__,
        python=platform.python_version(),
        platform=platform.platform(),
        cpu=_cpu_model(),
        cpu_count=os.cpu_count() or 1,
        packages={name: _version(name) for name in PACKAGES},
        mitsuba=mitsuba.to_dict(),
        llvm=llvm.to_dict() | {"DRJIT_LIBLLVM_PATH": os.environ.get("DRJIT_LIBLLVM_PATH")},
        usable_variants=usable,
        preferred_variant=preferred,
        ok=preferred is not None,
        fix=fix,
        warnings=warnings,
        cpu_features=cpu_features(),
    )


def format_environment(env: Environment) -> str:
    """Human-readable report of :func:`inspect_environment`."""
    llvm = env.llvm
    lines = [
        f"lightlab        {env.lightlab}",
        f"python          {env.python} ({sys.executable})",
        f"platform        {env.platform}",
        f"cpu             {env.cpu} x {env.cpu_count}",
    ]
    if env.cpu_features:
        lines.append(f"cpu features    {format_cpu_features(env.cpu_features)}")
    for name, version in env.packages.items():
        lines.append(f"{name:<15} {version or 'NOT INSTALLED'}")
    lib = llvm.get("library") or "none loaded"
    lines.append(f"libLLVM         {llvm.get('version') or '?'} ({lib})"
                 + (f" [DRJIT_LIBLLVM_PATH={llvm['DRJIT_LIBLLVM_PATH']}]" if llvm.get("DRJIT_LIBLLVM_PATH") else ""))
    lines.append(f"LLVM backend    {llvm['status']}: {llvm['message']}" + (" (cached)" if llvm.get("cached") else ""))
    lines.append(f"variants        usable: {', '.join(env.usable_variants) or 'none'}")
    lines.append(f"preferred       {env.preferred_variant or 'none'}")
    for w in env.warnings:
        lines.append(f"warning: {w}")
    if not env.ok:
        lines.append(f"error: no usable Mitsuba variant. Fix: {env.fix}")
    return "\n".join(lines)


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

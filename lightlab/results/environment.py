"""
Environment
===========

What a validation run depends on, as ``lightlab doctor`` reports it and as every results file
records it: Python and package versions, the CPU, which Mitsuba variants are usable, the libLLVM
Dr.Jit loads and whether its LLVM backend really works.

- :class:`Environment`, :func:`inspect_environment`, :func:`format_environment`.
- the CPU's instruction-set features (:mod:`lightlab.mitsuba_bridge.cpu`): the instruction-set features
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
from lightlab.mitsuba_bridge.cpu import cpu_features, format_cpu_features
from lightlab.mitsuba_bridge.variants import (
    LLVM_FIX,
    probe_llvm,
    probe_mitsuba,
    preferred_variant,
    usable_variants,
)

__all__ = ["Environment", "inspect_environment", "format_environment", "PACKAGES"]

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
    # the probe's message says what happened in words ("LLVM backend works (libLLVM 19.1.7)"); the status
    # word beside it only repeated it
    lines.append(f"LLVM backend    {llvm['message']}" + (" (cached)" if llvm.get("cached") else ""))
    lines.append(f"variants        usable: {', '.join(env.usable_variants) or 'none'}")
    lines.append(f"preferred       {env.preferred_variant or 'none'}")
    for w in env.warnings:
        lines.append(f"warning: {w}")
    if not env.ok:
        lines.append(f"error: no usable Mitsuba variant. Fix: {env.fix}")
    return "\n".join(lines)



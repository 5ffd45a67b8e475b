"""
Mitsuba runtime
===============

Imports Mitsuba lazily and sets its variant once per process: the variant asked for, else the one
``lightlab doctor``'s subprocess probe prefers (``llvm_ad_rgb`` when the LLVM backend really works,
``scalar_rgb`` otherwise, with one warning). An ``llvm_*`` variant is never set without that probe:
a libLLVM that cannot lower the kernels would abort the process.

- :func:`mitsuba` the module with its variant set; :func:`active_variant`; :func:`set_threads`;
  :func:`prepare_worker` (a worker process's set-up, :mod:`lightlab.execution`).
"""

from __future__ import annotations

import os
import sys
from importlib import metadata
from typing import Any

from lightlab.errors import LightlabError
from lightlab.mitsuba_bridge.plugin import register
from lightlab.mitsuba_bridge.variants import LLVM_FIX, preferred_variant, probe_llvm, probe_mitsuba, usable_variants

__all__ = ["mitsuba", "active_variant", "set_threads", "choose_variant", "versions", "prepare_worker"]

_STATE: dict[str, Any] = {}


def choose_variant(requested: str | None = None, spectral: bool = False) -> str:
    """The variant to use: ``requested`` if usable here, else the preferred one.

    Raises
    ------
    LightlabError
        The requested variant is unknown or unusable, or no variant is usable.
    """
    probe = probe_mitsuba()
    if probe.version is None:
        raise LightlabError(f"Mitsuba is not usable: {probe.message}")
    llvm = probe_llvm()
    usable = usable_variants(probe, llvm)
    if requested:
        if requested not in probe.variants:
            raise LightlabError(f"--variant {requested}: not a Mitsuba variant (compiled: {', '.join(probe.variants)})")
        if requested not in usable:
            why = llvm.message if requested.startswith("llvm_") else "no CUDA device" if requested.startswith("cuda_") else "unusable"
            raise LightlabError(f"--variant {requested}: not usable here ({why})")
        return requested
    variant = preferred_variant(usable, spectral=spectral)
    if variant is None:
        raise LightlabError(f"no usable Mitsuba variant; {LLVM_FIX}")
    if not variant.startswith("llvm_") and not _STATE.get("warned"):
        print(f"lightlab: warning: {llvm.message}; using the slower {variant}. Fix: {LLVM_FIX}", file=sys.stderr)
        _STATE["warned"] = True
    return variant


def mitsuba(variant: str | None = None, spectral: bool = False) -> Any:
    """Import Mitsuba with a usable variant set (once per process; later calls may switch variant).

    Parameters
    ----------
    variant
        A Mitsuba variant name, or None for the preferred one.
    spectral
        Prefer a spectral variant (scenes with spectra).
    """
    chosen = choose_variant(variant, spectral) if variant or "variant" not in _STATE else _STATE["variant"]
    if spectral != ("spectral" in chosen):
        # a spectral scene needs a spectral variant, an RGB scene an RGB one: the same backend if usable
        twin = chosen.replace("_rgb", "_spectral") if spectral else chosen.replace("_spectral", "_rgb")
        try:
            if ("spectral" in twin) != spectral:  # e.g. a mono variant: no twin of the right kind
                raise LightlabError(twin)
            chosen = choose_variant(twin, spectral)
        except LightlabError:
            chosen = choose_variant(None, spectral)
    import mitsuba as mi

    # compare with Mitsuba's own active variant: other code in the process may have switched it
    if _STATE.get("variant") != chosen or mi.variant() != chosen:
        mi.set_variant(chosen)
        _STATE["variant"] = chosen
        threads = os.environ.get("LIGHTLAB_THREADS")
        if threads:
            if not threads.isdigit() or int(threads) < 1:
                raise LightlabError(f"LIGHTLAB_THREADS={threads}: must be a positive integer (Dr.Jit worker threads)")
            set_threads(int(threads))

        register(mi)
    return mi


def active_variant() -> str | None:
    """The variant set by :func:`mitsuba`, or None before the first call."""
    return _STATE.get("variant")


def set_threads(n: int) -> None:
    """Dr.Jit's worker thread count (also used by the scalar variants)."""
    import drjit as dr

    dr.set_thread_count(int(n))
    _STATE["threads"] = int(n)


def threads() -> int:
    """Dr.Jit's thread count (default: the CPU count)."""
    import drjit as dr

    return int(dr.thread_count())


def versions() -> dict[str, str]:
    """Mitsuba and Dr.Jit versions (for reference provenance)."""
    return {"mitsuba": metadata.version("mitsuba"), "drjit": metadata.version("drjit")}


def prepare_worker(variant: str | None, threads: int | None, load: bool) -> None:
    """A worker process's set-up (run once per process by :mod:`lightlab.execution`): Dr.Jit's
    thread count (``threads``, so that workers x threads <= cores; None keeps the worker's own
    ``LIGHTLAB_THREADS`` or Dr.Jit's default) and, when the run renders with Mitsuba (``load``),
    Mitsuba imported with ``variant`` set (None: the preferred one), so that no unit pays for it and
    every worker renders in the client's variant."""
    if threads is not None:
        os.environ["LIGHTLAB_THREADS"] = str(int(threads))
    if load:
        mitsuba(variant)

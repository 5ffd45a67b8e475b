"""
Options shared by several commands
==================================

The argument types (:func:`positive_int`, :func:`dtype_name`), the options several commands take
(:func:`json_option`, :func:`mitsuba_options`, the help of a scene argument and of ``--refs``) and
:func:`mitsuba_setup`, which applies ``--variant`` and ``--threads`` before a command asks Mitsuba
for anything. Cheap to import: argparse only; Mitsuba is imported when a command sets it up.
"""

from __future__ import annotations

import argparse

__all__ = ["SCENE_HELP", "REFS_HELP", "positive_int", "dtype_name", "json_option", "mitsuba_options",
           "mitsuba_setup"]

SCENE_HELP = "a scene file, or the name of a reference scene"
REFS_HELP = ("one reference folder for every scene, read and written (or $LIGHTLAB_REFS_DIR); default: a shipped "
             "scene's committed reference_scenes/refs in a checkout, else the user cache ($LIGHTLAB_CACHE_DIR/refs, "
             "$XDG_CACHE_HOME/lightlab/refs or ~/.cache/lightlab/refs; a scene of yours in <name>-<hash of its "
             "path>), never the installed package")


def positive_int(text: str) -> int:
    """An argument type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def dtype_name(text: str) -> str:
    """``--dtype``: float64 or float32 (the precision of lightlab's computation)."""
    if text not in ("float64", "float32"):
        raise argparse.ArgumentTypeError(f"must be float64 or float32, got {text!r}")
    return text


def json_option(p: argparse.ArgumentParser) -> None:
    """``--json``: print the command's result as JSON."""
    p.add_argument("--json", action="store_true", help="emit JSON")


def mitsuba_options(p: argparse.ArgumentParser) -> None:
    """``--variant`` and ``--threads``, for every command that may run Mitsuba (see :func:`mitsuba_setup`)."""
    p.add_argument("--variant", help="Mitsuba variant (default: llvm_ad_rgb when usable, else scalar_rgb; "
                   "llvm_ad_spectral / scalar_spectral for spectral scenes)")
    p.add_argument("--threads", type=positive_int, help="Dr.Jit worker threads (default: the CPU count)")


def mitsuba_setup(args: argparse.Namespace) -> None:
    """Load Mitsuba in ``--variant`` (a bad variant is one line, exit 2) and apply ``--threads``."""
    from lightlab.mitsuba_bridge.runtime import mitsuba, set_threads

    mitsuba(getattr(args, "variant", None))
    if getattr(args, "threads", None):
        set_threads(args.threads)

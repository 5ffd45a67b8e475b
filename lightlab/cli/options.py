"""
Options shared by several commands
==================================

The argument types (:func:`positive_int`, :func:`dtype_name`), the options several commands take
(:func:`json_option`, :func:`mitsuba_options`, :func:`execution_options`, the help of a scene
argument and of ``--refs``), :func:`mitsuba_setup`, which applies ``--variant`` and ``--threads``
before a command asks Mitsuba for anything, and :func:`execution_setup`, which turns ``--workers``,
``--scheduler``, ``--batch`` and ``--resume`` into a session (:class:`lightlab.execution.Session`). Cheap to import: argparse only; Mitsuba is imported when a command sets it up.
"""

from __future__ import annotations

import argparse
import math

from lightlab.errors import LightlabError

__all__ = ["SCENE_HELP", "REFS_HELP", "positive_int", "dtype_name", "json_option", "mitsuba_options",
           "mitsuba_setup", "execution_options", "execution_setup", "parse_angles"]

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


def parse_angles(text: str | None) -> list[float] | None:
    """``--angles 0,30,60``: incidence angles in degrees, each in [0, 90)."""
    if text is None:
        return None
    angles = []
    for part in text.split(","):
        try:
            a = float(part)
        except ValueError:
            raise LightlabError(f"--angles {text}: {part!r} is not a number") from None
        if not math.isfinite(a) or not 0.0 <= a < 90.0:
            raise LightlabError(f"--angles {text}: {part!r} is not an incidence angle in [0, 90) degrees")
        angles.append(a)
    return angles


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


def execution_options(p: argparse.ArgumentParser, resume: bool = True) -> None:
    """``--workers``, ``--scheduler`` and ``--resume``: where a command's units of work run
    (:mod:`lightlab.execution`)."""
    g = p.add_argument_group("where the work runs")
    g.add_argument("--workers", type=positive_int, metavar="N",
                   help="local worker processes (default: one per core; 1 runs everything in this process, "
                        "the way to reproduce a run bit for bit)")
    g.add_argument("--scheduler", metavar="ADDRESS",
                   help="run on Dask: a scheduler's address (tcp://host:8786) or local:N for a LocalCluster of N "
                        "worker processes (needs pip install 'lightlab[distributed]')")
    g.add_argument("--batch", type=positive_int, metavar="K",
                   help="units of work sent to a worker as one task (default 1; a few hundred on a large cluster, "
                        "where each task costs the scheduler a few milliseconds)")
    if resume:
        g.add_argument("--resume", metavar="DIR",
                       help="keep each finished unit of work in DIR, and skip those already there (rerun the same "
                            "command with the same DIR after an interruption)")


def execution_setup(args: argparse.Namespace, run: dict):
    """The :class:`lightlab.execution.Session` of ``--workers`` / ``--scheduler`` / ``--batch`` /
    ``--resume`` for the run that ``run`` describes (its command and options, the ``--resume``
    folder's manifest), with the units' seconds of earlier runs on this machine (the longest start
    first: ``unit-seconds.json`` in lightlab's cache). The caller sets the workers' set-up."""
    from lightlab.execution import Session, UnitStore, UnitTimes, backend_from_options
    from lightlab.mitsuba_bridge.variants import cache_dir

    backend = backend_from_options(getattr(args, "workers", None), getattr(args, "scheduler", None),
                                   getattr(args, "batch", None))
    resume = getattr(args, "resume", None)
    return Session(backend, store=UnitStore(resume, run) if resume else None,
                   times=UnitTimes(cache_dir() / "unit-seconds.json"))

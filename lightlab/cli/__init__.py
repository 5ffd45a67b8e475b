"""
Command-line interface
======================

One subcommand per verb, one module per subcommand: each defines ``add_parser(subparsers)``, its
options beside its ``run(args)``, which takes the parsed arguments and returns an exit status
(0 pass, 1 a verdict failed). A user's mistake (:class:`lightlab.errors.LightlabError`, a bad
argument included) prints one line and exits with status 2; ``--debug`` shows the traceback.

- ``lightlab doctor [--json] [--no-cache]``: the environment a validation run depends on.
- ``lightlab scenes [--json]``: the reference scenes and their checks.
- ``lightlab render SCENE [--out FILE.exr] [--spp N] [--camera NAME] [--renderer lightlab|mitsuba]
  [--dtype float64|float32]``: radiance images.
- ``lightlab probe SCENE [--json] [--renderer lightlab|mitsuba]``: irradiance and radiance at the
  scene's probes.
- ``lightlab reference SCENE... | --all [--spp N] [--refs DIR]``: (re)generate Mitsuba references.
- ``lightlab compare SCENE [--json] [--out DIR] [--refresh]``: lightlab against Mitsuba.
- ``lightlab energy BRDF [--param k=v ...] [--angles 0,30,60,89] [--json] [--dtype float64|float32]``:
  energy conservation.
- ``lightlab audit SPEC [--param k=v ...] [--angles 0,30,60,80] [--samples N] [--seed S] [--resolution R]
  [--json]``: the sampling audit of a BRDF (chi-square of sample against pdf, pdf integral, weights).
- ``lightlab audit-mitsuba [--angles ...] [--samples N] [--seed S] [--json]``: the same audit of Mitsuba's BSDFs.
- ``lightlab bench [--json] [--scenes a,b] [--budget N] [--seeds K] [--tiny]``: error against run time.
- ``lightlab units SCENE | VALUE UNIT [--spectrum S] | --table [--json]``: photometric values.
- ``lightlab stability [--json] [--no-mitsuba]``: stiff and extreme cases, lightlab and Mitsuba.
- ``lightlab selftest [--json] [--scenes a,b] [--no-mitsuba]``: planted faults, every verdict must flip.
- ``lightlab sweep BRDF --grid NAME=SPEC [--grid ...] [--param k=v] [--angles ...] [--out DIR] [--json]``:
  the energy analysis over a grid of BRDF parameters (sweep.json and a heat-map page).
- ``lightlab report [--out DIR] [--scenes a,b] [--quick] [--refresh-references] [--from results.json]``:
  the validation report (results.json + a self-contained index.html; publishing is
  :mod:`lightlab.report.publish`).

The long commands (report, reference, bench, stability, selftest, sweep) also take ``--workers N``,
``--scheduler ADDRESS|local:N``, ``--batch K`` and ``--resume DIR``: where their units of work run
(:mod:`lightlab.execution`, :func:`lightlab.cli.options.execution_options`).

This package holds the parser (:func:`build_parser`, :func:`main`) and, in
:mod:`lightlab.cli.options`, the options several commands share. The command modules import only
argparse and the standard library at module level; what a command needs is imported when it runs,
so ``lightlab --help`` and a bad argument answer without loading numpy, Mitsuba or matplotlib.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

from lightlab import __version__, interrupt
from lightlab.cli import (
    audit,
    audit_mitsuba,
    bench,
    compare,
    doctor,
    energy,
    probe,
    reference,
    render,
    report,
    scenes,
    selftest,
    stability,
    sweep,
    units,
)
from lightlab.errors import EXIT_BAD_INPUT, LightlabError

__all__ = ["main", "build_parser", "COMMANDS"]

COMMANDS = (doctor, scenes, render, probe, reference, compare, energy, audit, audit_mitsuba, bench, units, stability,
            selftest, sweep, report)
"""The command modules, in the order ``lightlab --help`` lists them."""


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument as one line (exit status 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        # main() prints "lightlab: error: ..."; name the subcommand once, not the program twice
        command = self.prog.removeprefix("lightlab").strip()
        raise LightlabError(f"{command}: {message}" if command else message)


def build_parser() -> argparse.ArgumentParser:
    """The ``lightlab`` argument parser with every subcommand."""
    parser = _Parser(prog="lightlab", description="Physically based validation of lighting models.")
    parser.add_argument("--version", action="version", version=f"lightlab {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for command in COMMANDS:
        command.add_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lightlab`` command; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    interrupt.install()
    try:
        args = parser.parse_args(argv)
        func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
        if func is None:
            parser.print_help(sys.stderr)
            return EXIT_BAD_INPUT
        return func(args)
    except LightlabError as exc:
        if debug:
            raise
        print(f"lightlab: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("lightlab: interrupted", file=sys.stderr)
        if "drjit" in sys.modules:
            # Dr.Jit's worker threads may still be inside a kernel the interrupt cut short; letting
            # Python finalise around them aborts the process (SIGABRT, "the GIL released ... Python
            # runtime state: finalizing"). Everything of ours is already cleaned up (publish removed
            # its temporary folder): leave at once, with the interrupt's status.
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(130)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. '| head'): not an error of ours; silence the flush at exit
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0

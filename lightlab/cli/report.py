"""``lightlab report``: measure (results.json), then publish (index.html) into ``--out``.

The measuring is :func:`lightlab.results.measure.run_suite`; the publishing (a temporary folder
beside ``--out``, renamed into place, the previous report kept beside it) is
:mod:`lightlab.report.publish`."""

from __future__ import annotations

import argparse
from pathlib import Path

from lightlab.errors import LightlabError

from lightlab.cli.options import execution_options, execution_setup, mitsuba_options

DEFAULT_OUT = "reports/latest"
"""``--out`` when none is given: its folder (``reports/`` here) is created when missing."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("report", help="the validation report: every scene, Mitsuba and energy")
    p.add_argument("--out", help="report folder (default reports/latest; the previous "
                   "report is kept beside it as reports/previous)")
    p.add_argument("--scenes", help="comma-separated scene names or files (default: all reference scenes)")
    p.add_argument("--quick", action="store_true", help="cached references and a small energy table")
    p.add_argument("--refresh-references", action="store_true", help="re-render every Mitsuba reference")
    p.add_argument("--from", dest="from_results", help="rebuild the page from an existing results.json")
    p.add_argument("--sections", help="with --scenes: the global sections to run as well, comma-separated, of "
                   "energy, furnace, stability, colour-values, bench (a full report runs them all; a report of "
                   "given scenes only what they need: the energy of their own BRDFs, the stability cases of "
                   "their features)")
    p.add_argument("--brdf", action=_BRDF, dest="brdfs", default=[], metavar="SPEC",
                   help="add a BRDF to the energy section (its albedo curve, maximum, verdict and white furnace): "
                        "a built-in name or path/to/file.py:Class (repeatable; each --param after it sets its parameters)")
    p.add_argument("--param", action=_Param, dest="brdfs", metavar="NAME=VALUE",
                   help="a parameter of the --brdf before it (repeatable)")
    p.add_argument("--bench", action="store_true", help="measure error against run time also with --quick "
                   "(full runs always do)")
    mitsuba_options(p)
    execution_options(p)
    p.set_defaults(func=run)


class _BRDF(argparse.Action):
    """``--brdf SPEC``: a new ``[spec, {}]`` entry of ``args.brdfs``."""

    def __call__(self, parser, namespace, value, option_string=None):
        entries = list(getattr(namespace, self.dest) or [])
        entries.append([value, {}])
        setattr(namespace, self.dest, entries)


class _Param(argparse.Action):
    """``--param NAME=VALUE``: a parameter of the last ``--brdf``."""

    def __call__(self, parser, namespace, value, option_string=None):
        entries = list(getattr(namespace, self.dest) or [])
        if not entries:
            raise LightlabError(f"--param {value}: names a parameter of a --brdf; give --brdf SPEC first")
        if "=" not in value or not value.split("=", 1)[0].strip():
            raise LightlabError(f"--param {value}: expected name=value")
        name, text = value.split("=", 1)
        entries[-1][1][name.strip()] = text.strip()
        setattr(namespace, self.dest, entries)


def run(args: argparse.Namespace) -> int:
    """Measure (results.json), then publish (index.html); exit 0 all pass, 1 any fails."""
    from lightlab.report.publish import check_destination, publish, write_report
    from lightlab.results import read_results

    sections = [x for x in args.sections.split(",") if x] if args.sections else None
    if sections and not args.scenes:
        raise LightlabError("--sections: names the global sections to add to a report of given scenes (--scenes); "
                            "a full report runs every section")
    if sections:
        from lightlab.results.measure import GLOBAL_SECTIONS

        unknown = [x for x in sections if x not in GLOBAL_SECTIONS]
        if unknown:
            raise LightlabError(f"--sections: unknown section {unknown[0]!r} (allowed: {', '.join(GLOBAL_SECTIONS)})")
    named = []
    if args.brdfs:
        if args.from_results:
            raise LightlabError("--brdf: measures a BRDF, and --from only publishes a results document")
        from lightlab.physics.brdfs.user import load_brdf, parse_value

        # every one loaded and checked before anything runs; the document records the parsed values
        named = [(spec, {k: parse_value(v) for k, v in params.items()}, load_brdf(spec, params))
                 for spec, params in args.brdfs]
    shown = DEFAULT_OUT if args.out is None else args.out
    create_parent = args.out is None  # the default's reports/ folder; a given --out's folder must exist
    out = Path(shown).resolve()
    check_destination(out, shown=shown, create_parent=create_parent)
    session = None
    if not args.from_results:
        session = execution_setup(args, {
            "command": "report", "scenes": args.scenes, "quick": args.quick, "sections": args.sections,
            "brdfs": args.brdfs, "bench": args.bench, "variant": args.variant,
            "refresh_references": args.refresh_references})
    elif args.workers or args.scheduler or args.resume:
        raise LightlabError("--from publishes a results document and runs no units: drop --workers, --scheduler "
                            "and --resume")
    if args.from_results:
        doc = read_results(args.from_results)  # validated: its summary is the one its records give
        source = Path(args.from_results).resolve().parent
    else:
        doc = None
        source = None

    def build(work: Path) -> dict:
        measured = doc
        if measured is None:
            from lightlab.results.measure import run_suite

            scenes = [s for s in args.scenes.split(",") if s] if args.scenes else None
            if args.threads:
                from lightlab.mitsuba_bridge.runtime import set_threads

                set_threads(args.threads)
            measured = run_suite(work, scenes, quick=args.quick, refresh=args.refresh_references,
                                 variant=args.variant, bench=True if args.bench else None, sections=sections,
                                 brdfs=named, session=session)
            measured["options"]["threads"] = args.threads
        write_report(measured, work, artefacts_from=source)
        return measured

    doc = publish(build, out, shown=shown, create_parent=create_parent)
    from lightlab.checks.summary import exit_status, summary_line

    print(f"lightlab report: {summary_line(doc['summary'])}; {out / 'index.html'}")
    return exit_status(doc["summary"])

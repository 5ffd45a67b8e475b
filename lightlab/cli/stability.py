"""``lightlab stability``: numerical stability on stiff and extreme cases, lightlab and Mitsuba."""

from __future__ import annotations

import argparse
import json

from lightlab.cli.options import execution_options, execution_setup, json_option, mitsuba_options, mitsuba_setup


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("stability", help="numerical stability on stiff and extreme cases")
    json_option(p)
    p.add_argument("--no-mitsuba", action="store_true", help="lightlab's cases only")
    mitsuba_options(p)
    execution_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """The extreme-case suite: lightlab (float64) and Mitsuba (float32) against high-precision truths."""
    from lightlab.checks.stability import run_stability, summary_lines
    from lightlab.results import jsonable

    from lightlab.results.work import worker_setup

    session = execution_setup(args, {"command": "stability", "no_mitsuba": args.no_mitsuba, "variant": args.variant})
    if not args.no_mitsuba:
        mitsuba_setup(args)
    session.init = worker_setup(args.variant, session.threads_per_worker(), not args.no_mitsuba)
    result = run_stability(with_mitsuba=not args.no_mitsuba, session=session, progress=None)
    if args.json:
        print(json.dumps(jsonable(result), indent=1))
    else:
        for line in summary_lines(result):
            print(line)
    bad = [c for c in result["cases"] if c.get("verdict") == "fail"]  # "data" is a finding, not a failure
    return 0 if not bad else 1

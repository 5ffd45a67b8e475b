"""``lightlab selftest``: plant faults in what each check judges; every verdict must flip."""

from __future__ import annotations

import argparse
import json

from lightlab.cli.options import execution_options, execution_setup, json_option, mitsuba_options, mitsuba_setup


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("selftest", help="plant faults in what each check judges: every verdict must flip; "
                              "the smallest error each check detects")
    json_option(p)
    p.add_argument("--scenes", help="comma-separated scene names or files (default: every RGB reference scene); "
                   "faults are planted in the reference scenes among them, sensitivity is measured on all")
    p.add_argument("--no-mitsuba", action="store_true", help="lightlab's records only (Mitsuba faults not evaluated)")
    mitsuba_options(p)
    execution_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Plant every fault of the matrix and measure each check's smallest detected error; exit 0 when
    every planted fault is detected and every unperturbed case passes."""
    from lightlab.checks.selftest import selftest, selftest_lines
    from lightlab.results import jsonable
    from lightlab.results.environment import inspect_environment

    with_mitsuba = not args.no_mitsuba and inspect_environment().ok
    if with_mitsuba:
        mitsuba_setup(args)
    scenes = None
    if args.scenes:
        from lightlab.scene import load_scene

        scenes = [load_scene(s) for s in args.scenes.split(",") if s]  # a bad name is one line, exit 2
    from lightlab.results.work import worker_setup

    session = execution_setup(args, {"command": "selftest", "scenes": args.scenes, "no_mitsuba": args.no_mitsuba,
                                     "variant": args.variant})
    session.init = worker_setup(args.variant, session.threads_per_worker(), with_mitsuba)
    with session.opened():
        doc = selftest(with_mitsuba=with_mitsuba, scenes=scenes, session=session, progress=None)
    if args.json:
        print(json.dumps(jsonable(doc), indent=1))
    else:
        for line in selftest_lines(doc):
            print(line)
    # the last line's verdict: every planted fault detected, and (the whole matrix) every check covered
    return 0 if all(r["detected"] for r in doc["faults"]) and not doc["summary"]["checks_without"] else 1

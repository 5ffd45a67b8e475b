"""``lightlab bench``: error against run time, lightlab against Mitsuba (a benchmark: prints figures)."""

from __future__ import annotations

import argparse
import json

from lightlab.cli.options import execution_options, execution_setup, json_option, mitsuba_options, mitsuba_setup, positive_int

def add_parser(subparsers) -> None:
    p = subparsers.add_parser("bench", help="benchmark: error against run time, lightlab vs Mitsuba")
    json_option(p)
    p.add_argument("--scenes", help="comma-separated scenes (default: the seven image scenes of "
                   "lightlab.results.bench.DEFAULT_SCENES: lambert_sphere, radiance_invariance, spotlight, area_light, "
                   "phong_vs_blinn, fog_exponential, area_shadow)")
    p.add_argument("--budget", type=positive_int, default=4096, help="largest Mitsuba spp of the sweep")
    p.add_argument("--seeds", type=positive_int, default=3, help="independent Mitsuba seeds per spp")
    p.add_argument("--tiny", action="store_true", help="a tiny budget (seconds): checks that it runs")
    mitsuba_options(p)
    execution_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Error against run time for both renderers and the energy table (a benchmark, prints figures)."""
    from lightlab.execution import Backend
    from lightlab.results import jsonable
    from lightlab.results.bench import DEFAULT_SCENES, main_lines, run_bench
    from lightlab.results.work import worker_setup

    scenes = [s for s in args.scenes.split(",") if s] if args.scenes else list(DEFAULT_SCENES)
    session = execution_setup(args, {"command": "bench", "scenes": scenes, "budget": args.budget,
                                            "seeds": args.seeds, "tiny": args.tiny, "variant": args.variant})
    if args.workers is None and args.scheduler is None:
        session.backend = Backend("serial")  # a benchmark measures one thing at a time unless asked otherwise
    session.init = worker_setup(args.variant, session.threads_per_worker(), True)
    mitsuba_setup(args)
    result = run_bench(scenes=None if args.tiny and not args.scenes else scenes, budget_spp=args.budget,
                       seeds=args.seeds, tiny=args.tiny, variant=args.variant, threads=args.threads,
                       session=session)
    if args.json:
        print(json.dumps(jsonable(result), indent=1))
    else:
        for line in main_lines(result):
            print(line)
    return 0

"""``lightlab doctor``: the environment a validation run depends on."""

from __future__ import annotations

import argparse
import json
import sys

from lightlab.cli.options import json_option


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("doctor", help="check the environment (Mitsuba variants, libLLVM)")
    json_option(p)
    p.add_argument("--no-cache", action="store_true", help="probe the LLVM backend again")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print the environment; exit 0 when a Mitsuba variant is usable, 1 otherwise."""
    from lightlab.results.environment import format_environment, inspect_environment

    env = inspect_environment(use_cache=not args.no_cache)
    if args.json:
        print(json.dumps(env.to_dict(), indent=2))
    else:
        print(format_environment(env))
    if not env.ok:
        print(f"lightlab doctor: no usable Mitsuba variant. Fix: {env.fix}", file=sys.stderr)
    return 0 if env.ok else 1

"""``lightlab audit-mitsuba``: Mitsuba's BSDFs, their sample weights against the quadrature of their eval."""

from __future__ import annotations

import argparse
import json

from lightlab.cli.options import json_option, mitsuba_options, mitsuba_setup, positive_int


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("audit-mitsuba", help="Mitsuba's BSDFs: sample weights against the quadrature of eval")
    json_option(p)
    p.add_argument("--samples", type=positive_int, default=1_000_000, help="sample-weight draws per case")
    mitsuba_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Mitsuba's BSDFs: mean sample weight against lightlab's quadrature of their eval."""
    from lightlab.checks.audit import audit

    mitsuba_setup(args)
    rows = audit(samples=args.samples)
    if args.json:
        print(json.dumps([r.to_dict() for r in rows], indent=2))
    else:
        print(f"{'BSDF':<42} {'theta':>5} {'quadrature':>12} {'sample mean':>12} {'z':>7}  verdict")
        for r in rows:
            verdict = "consistent" if r.consistent else "SAMPLING AND EVAL DISAGREE"
            print(f"{r.bsdf:<42} {r.theta_deg:5.1f} {r.quadrature:12.7f} {r.sample_mean:12.7f} {r.z:7.2f}  {verdict}")
    return 0 if all(r.consistent for r in rows) else 1

"""``lightlab audit-mitsuba``: the sampling audit (``lightlab audit``) run on Mitsuba's own BSDFs:
chi-square of ``bsdf.sample`` against ``bsdf.pdf``, the pdf's integral and support, each returned
weight against eval cos / pdf, and the mean weight against lightlab's quadrature of ``bsdf.eval``."""

from __future__ import annotations

import argparse

from lightlab.cli.audit import TESTS_HELP, audit_options, emit, parse_audit_angles
from lightlab.cli.options import mitsuba_options, mitsuba_setup
from lightlab.errors import LightlabError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("audit-mitsuba", help="Mitsuba's BSDFs: the sampling audit (sample, pdf, eval)",
                              description="The sampling audit of Mitsuba's diffuse and roughconductor BSDFs "
                              "(Beckmann and GGX, alpha 0.05, 0.3, 1, with and without visible-normal sampling).",
                              epilog=TESTS_HELP.split("\n\nthe BRDF:")[0] + "\n",
                              formatter_class=argparse.RawDescriptionHelpFormatter)
    audit_options(p)
    mitsuba_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Mitsuba's BSDFs: the sampling audit, one Sidak family over all of them."""
    from lightlab.checks.audit import audit_mitsuba
    from lightlab.checks.sampling import HemisphereGrid
    from lightlab.mitsuba_bridge.runtime import active_variant

    angles = parse_audit_angles(args.angles)
    mitsuba_setup(args)
    variant = active_variant() or ""
    if not variant.startswith(("llvm_", "cuda_")):
        raise LightlabError(f"audit-mitsuba queries Mitsuba's BSDFs on millions of directions at once: it needs a "
                            f"vectorised variant (llvm_ad_rgb), not {variant or 'none'}")
    audits = audit_mitsuba(angles_deg=angles, samples=args.samples, seed=args.seed,
                           grid=HemisphereGrid(args.resolution, 2 * args.resolution))
    return emit(audits, "audit-mitsuba", args.json)

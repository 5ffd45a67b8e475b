"""``lightlab energy``: energy conservation of a BRDF (built-in or the user's own)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from lightlab.cli.options import dtype_name, json_option, mitsuba_options, mitsuba_setup, parse_angles, positive_int
from lightlab.errors import LightlabError


USER_BRDF_HELP = """\
your own BRDF: a Python class, named path/to/file.py:ClassName (or package.module:ClassName),
built with the --param values as keyword arguments; only eval is required:

  class MyBRDF:
      def __init__(self, alpha=0.3): ...
      def eval(self, wi, wo):        # (N, 3) unit directions, local frame (z = normal), both away
          ...                        # from the surface -> f in 1/sr, (N,) or (N, 3) RGB; no cosine
      def sample(self, u1, u2, wi):  # optional: (N,) uniforms -> wo (N, 3); helps find sharp lobes
      def pdf(self, wi, wo):         # optional: solid-angle pdf in 1/sr, (N,)

portable (runs in Mitsuba too, so --furnace works): every method takes the array namespace xp and
directions as lightlab.physics.arrays.Vec3 (components .x, .y, .z), using only xp's functions:

      def eval(self, wi, wo, xp=NUMPY):        # -> f: one array (grey) or (R, G, B)
      def sample(self, u1, u2, wi, xp=NUMPY):  # optional, with pdf: -> wo as a Vec3
      def pdf(self, wi, wo, xp=NUMPY):         # optional, with sample: solid-angle pdf (1/sr)

example: lightlab energy my_brdfs.py:GGX --param alpha=0.3 --html ggx.html
"""
"""The ``--help`` epilog: the user BRDF interface of :mod:`lightlab.physics.brdfs.user` in a few lines."""


FURNACE_ANGLES = (0.0, 30.0, 60.0, 80.0)
"""Viewing angles (degrees) of ``--furnace`` without ``--angles``."""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("energy", help="energy conservation of a BRDF (built-in or your own)",
                              description="Energy conservation of a BRDF: its directional albedo at each incidence "
                              "by deterministic quadrature, reciprocity and positivity; exit 0 when it conserves "
                              "energy, 1 when it gains, 2 for bad input.",
                              epilog=USER_BRDF_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("brdf", help="a built-in name (lambert, phong, modified-phong, blinn-phong, normalized-blinn-phong, "
                   "blinn-phong-exact, beckmann) or path/to/file.py:ClassName or package.module:ClassName")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="a BRDF parameter (repeatable)")
    p.add_argument("--angles", help="incidence angles in degrees, comma-separated (default: a dense sweep)")
    p.add_argument("--hemispherical", action="store_true",
                   help="also compute the hemispherical albedo (the verdict does not need it: about as much work "
                   "again as the curve)")
    json_option(p)
    p.add_argument("--html", help="also write a small HTML page with the albedo curve")
    p.add_argument("--furnace", action="store_true", help="also render the BRDF in Mitsuba's white furnace (at "
                   f"the --angles, default {', '.join(f'{a:g}' for a in FURNACE_ANGLES)} degrees)")
    p.add_argument("--furnace-spp", type=positive_int, default=65536, help="white-furnace samples per angle")
    p.add_argument("--dtype", type=dtype_name, default="float64", metavar="float64|float32",
                   help="precision of the quadrature (default float64)")
    mitsuba_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Energy conservation of a BRDF: albedo per angle, reciprocity, positivity, verdict."""
    from lightlab.checks.energy.engine import analyse_brdf
    from lightlab.physics.brdfs.user import UserBRDF, load_brdf, parse_params

    brdf = load_brdf(args.brdf, parse_params(args.param or []))
    angles = parse_angles(args.angles)
    if args.furnace and isinstance(brdf, UserBRDF) and brdf.numpy_only:
        raise LightlabError(f"--furnace: {brdf.numpy_only} (write eval(self, wi, wo, xp) against the array "
                            "namespace: see lightlab energy --help)")
    report = analyse_brdf(brdf, angles_deg=angles, dtype=args.dtype, hemispherical=args.hemispherical)
    doc = report.to_dict()
    if args.furnace:
        from lightlab.checks.furnace import white_furnace

        mitsuba_setup(args)
        rows = white_furnace(brdf, FURNACE_ANGLES if angles is None else angles, spp=args.furnace_spp,
                             variant=args.variant)
        doc["white_furnace"] = [r.to_dict() for r in rows]
    if args.html:
        from lightlab.report import build_energy_page

        build_energy_page(doc, Path(args.html))
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(report.summary())
        for r in doc.get("white_furnace", []):
            print(f"  white furnace (Mitsuba path tracer, {r['spp']} spp) at {r['theta_deg']:g} deg: "
                  f"{r['mitsuba']:.5f} +- {r['standard_error']:.1e} vs lightlab's quadrature {r['lightlab']:.5f} "
                  f"(z {r['z']:+.2f}: {'agrees' if r['passed'] else 'DISAGREES'})")
    furnace_ok = all(r["passed"] for r in doc.get("white_furnace", []))
    if not furnace_ok:
        return 1
    return 0 if doc["verdict"] == "conserving" else 1

"""``lightlab audit SPEC``: the sampling audit of a BRDF (chi-square of sample against pdf, the pdf's
integral, its support, the mean weight against the albedo); the table and verdict line here are
also ``lightlab audit-mitsuba``'s."""

from __future__ import annotations

import argparse
import json

from lightlab.cli.options import json_option, positive_int
from lightlab.errors import LightlabError

DEFAULT_ANGLES = "0,30,60,80"
"""``--angles`` by default (:data:`lightlab.checks.audit.INCIDENCES_DEG`)."""

TESTS_HELP = """\
tests at each incidence theta_i (wi = (sin theta_i, 0, cos theta_i)), N samples drawn with numpy's
PCG64 from --seed:
  chi-square     the valid samples binned on an equal-area grid over the hemisphere (--resolution
                 bands in cos theta x twice as many in phi) against the pdf integrated over each
                 cell (Mitsuba 3's chi2 test: cells with fewer than 5 expected samples pooled)
  pdf integral   the pdf's integral over the hemisphere = 1 - the fraction of failed samples
                 (returned on or below the horizon), within noise and the quadrature's error
  pdf support    pdf >= 0, and > 0 wherever a sample lands with f > 0
  mean weight    the mean of f cos(theta_o) / pdf = lightlab's quadrature of the albedo (z-test)
  sample weights (samplers that return weights, e.g. Mitsuba's) each = f cos / pdf
chi-square, pdf integral and mean weight are Sidak-corrected together to a family-wise 0.01.
exit 0: every test passes; 1: a test failed (the last line names it and the worst direction);
2: bad input (a bad spec, a BRDF without sample and pdf, bad --angles).

the BRDF: a user class path/to/file.py:ClassName (or package.module:ClassName) with
  eval(wi, wo) -> f (1/sr), sample(u1, u2, wi) -> wo (N, 3), pdf(wi, wo) -> solid-angle pdf (1/sr)
(see lightlab energy --help). lightlab's built-in BRDFs have no sample/pdf (exit 2).

example: lightlab audit my_brdfs.py:GGX --param alpha=0.3 --angles 0,45,80 --samples 1e6
"""


def samples_count(text: str) -> int:
    """``--samples``: a positive integer, ``1e6`` notation accepted."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if not (value >= 1 and value == int(value) and value < 2**53):
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return int(value)


def seed_value(text: str) -> int:
    """``--seed``: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {value}")
    return value


def audit_options(p: argparse.ArgumentParser) -> None:
    """The options ``audit`` and ``audit-mitsuba`` share."""
    p.add_argument("--angles", default=DEFAULT_ANGLES, help=f"incidence angles in degrees, each in [0, 90), "
                   f"comma-separated (default {DEFAULT_ANGLES})")
    p.add_argument("--samples", type=samples_count, default=1_000_000, help="samples per incidence (default 1e6)")
    p.add_argument("--seed", type=seed_value, default=0, help="PCG64 seed of the uniforms (default 0)")
    p.add_argument("--resolution", type=positive_int, default=50,
                   help="chi-square grid: bands in cos theta (default 50; twice as many in phi)")
    json_option(p)


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("audit", help="the sampling audit of a BRDF: sample against pdf, eval",
                              description="The sampling audit of a BRDF with sample and pdf: a chi-square test of "
                              "sample against pdf, the pdf's integral, its support, and the mean sample weight "
                              "against lightlab's quadrature of the albedo, at each incidence.",
                              epilog=TESTS_HELP, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("brdf", help="path/to/file.py:ClassName or package.module:ClassName (with sample and pdf)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE", help="a BRDF parameter (repeatable)")
    audit_options(p)
    p.set_defaults(func=run)


def parse_audit_angles(text: str) -> list[float]:
    """``--angles``: lightlab's angle list (:func:`lightlab.checks.energy.engine.parse_angles`),
    each below 90 degrees (a sampler has nothing to sample from the horizon)."""
    from lightlab.checks.energy.engine import parse_angles

    angles = parse_angles(text)
    at_90 = [a for a in angles if a >= 90.0]
    if at_90:
        raise LightlabError(f"--angles {text!r}: the sampling audit needs incidences below 90 degrees, got {at_90[0]:g}")
    return angles


def table(audits, command: str) -> list[str]:
    """The table of one or several audits (one row per BRDF and incidence) and the verdict line."""
    from lightlab.checks.audit import SIGNIFICANCE, TESTS, format_number as g, verdict_line

    many = len(audits) > 1
    width = max([len("BRDF")] + [len(a.brdf) for a in audits]) if many else 0
    pad = (lambda text: f"{text:<{width}} ") if many else (lambda text: "")
    a = audits[0]
    what = f"{len(audits)} BSDFs" if many else a.brdf + (f" ({', '.join(f'{k}={v}' for k, v in a.params.items())})"
                                                         if a.params else "")
    lines = [f"{what}: {a.samples:,} samples per incidence (seed {a.seed}), grid {a.grid.rows} x {a.grid.columns} "
             f"cells; chi-square, pdf integral and mean weight at level {g(a.alpha)} each (Sidak over {a.family} "
             f"tests, family-wise {SIGNIFICANCE:g})",
             pad("BRDF") + f"{'theta_i':>7} {'failed':>8} {'chi2/dof':>8} {'p':>8} {'pdf integral':>12} "
             f"{'1 - failed':>10} {'p':>8} {'mean weight':>11} {'albedo':>8} {'z':>7}  verdict",
             pad("") + f"{'(deg)':>7} {'(frac.)':>8}"]
    for a in audits:
        for i in a.incidences:
            c = int(max(range(len(i.mean_weight)), key=lambda k: abs(i.mean_weight[k] - i.albedo[k])))
            chi = i.chi2
            p_int = i.test("pdf_integral").statistic
            z_w = i.test("mean_weight").statistic * (1.0 if i.mean_weight[c] >= i.albedo[c] else -1.0)
            bad = [TESTS[t.test] for t in i.tests if not t.passed]
            verdict = "pass" if not bad else "FAIL: " + ", ".join(bad)
            lines.append(pad(a.brdf) + f"{i.theta_deg:>7g} {g(i.failed_fraction):>8} "
                         f"{(g(chi.statistic / chi.dof) if chi.dof >= 1 else '-'):>8} {g(chi.p_value):>8} "
                         f"{g(i.pdf_integral):>12} {g(1.0 - i.failed_fraction):>10} {g(p_int):>8} "
                         f"{g(i.mean_weight[c]):>11} {g(i.albedo[c]):>8} {g(z_w):>7}  {verdict}")
    lines.append(verdict_line(audits, command))
    return lines


def emit(audits, command: str, as_json: bool) -> int:
    """Print the table (or JSON) and return the exit status."""
    from lightlab.checks.audit import verdict_line

    passed = all(a.passed for a in audits)
    if as_json:
        doc = {"command": command, "passed": passed, "verdict": verdict_line(audits, command),
               "audits": [a.to_dict() for a in audits]}
        print(json.dumps(doc, indent=2))
    else:
        print("\n".join(table(audits, command)))
    return 0 if passed else 1


def run(args: argparse.Namespace) -> int:
    """The sampling audit of one BRDF."""
    from lightlab.checks.audit import audit_brdf
    from lightlab.checks.sampling import HemisphereGrid
    from lightlab.physics.brdfs.user import load_brdf, parse_params

    angles = parse_audit_angles(args.angles)
    brdf = load_brdf(args.brdf, parse_params(args.param))
    result = audit_brdf(brdf, angles, samples=args.samples, seed=args.seed,
                        grid=HemisphereGrid(args.resolution, 2 * args.resolution))
    return emit([result], "audit", args.json)

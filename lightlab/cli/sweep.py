"""``lightlab sweep BRDF --grid NAME=SPEC ...``: the energy analysis of every point of a parameter grid,
run as units of work (:mod:`lightlab.execution`), written as ``sweep.json`` and a page."""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from lightlab.cli.options import execution_options, execution_setup, json_option, parse_angles
from lightlab.errors import LightlabError

EPILOG = """\
grid axes (repeat --grid; the first two span the page's heat map):
  exponent=0.1:1e6:log:1000   1000 values evenly spaced in log from 0.1 to 1e6
  kd=0:0.5:lin:6              6 values evenly spaced from 0 to 0.5
  kd=0,0.2,0.5                these values (words too: masking=separable,height-correlated)

examples:
  lightlab sweep normalized-blinn-phong --grid exponent=0.1:1e6:log:1000
  lightlab sweep blinn-phong --grid exponent=1:1e4:log:200 --grid kd=0,0.2,0.5 --param ks=0.5
  lightlab sweep my_brdfs.py:MyGGX --grid alpha=0.01:1:log:50 --scheduler tcp://head:8786

exit status: 0 every point conserves energy, 1 a point gains energy or failed, 2 bad input.
"""


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="energy conservation over a grid of BRDF parameters (a heat map)",
                              description="The energy analysis of a BRDF at every point of a parameter grid: the "
                              "largest directional albedo and its incidence per point, the points that gain energy "
                              "first; written as DIR/sweep.json and DIR/index.html.",
                              epilog=EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("brdf", help="a built-in name or path/to/file.py:ClassName (see lightlab energy --help)")
    p.add_argument("--grid", action="append", required=True, metavar="NAME=SPEC",
                   help="an axis of the grid: NAME=start:stop:log:N, NAME=start:stop:lin:N or NAME=a,b,c (repeatable)")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="a parameter every point shares (repeatable)")
    p.add_argument("--angles", help="incidence angles in degrees, comma-separated: each point's albedo curve at "
                   "them (default: the engine's own sweep of incidences, maximum only)")
    p.add_argument("--out", help="folder of sweep.json and index.html (default reports/sweep-<brdf>)")
    json_option(p)
    execution_options(p)
    p.set_defaults(func=run)


def default_out(spec: str) -> str:
    """``reports/sweep-<name>``: the built-in's name, or a user class's, lower case."""
    name = spec.rpartition(":")[2] or spec
    return f"reports/sweep-{re.sub(r'[^a-z0-9-]+', '-', name.lower()).strip('-') or 'brdf'}"


def run(args: argparse.Namespace) -> int:
    from lightlab.checks.energy.sweep import parse_axis, sweep_document, sweep_units
    from lightlab.io import write_text_atomically
    from lightlab.physics.brdfs.user import load_brdf, parse_params, parse_value

    axes = [parse_axis(g) for g in args.grid]
    fixed = {k: parse_value(v) for k, v in parse_params(args.param or []).items()}
    clash = [a.name for a in axes if a.name in fixed]
    if clash:
        raise LightlabError(f"--param {clash[0]}: is also a --grid axis; give it one way")
    angles = parse_angles(args.angles)
    out = Path(args.out or default_out(args.brdf))
    if out.exists() and not out.is_dir():
        raise LightlabError(f"--out {out}: exists and is not a folder")
    if args.out is not None and not out.parent.is_dir():
        raise LightlabError(f"--out {out}: its folder {out.parent} does not exist")
    # a user BRDF's file by its absolute path: workers started elsewhere (a Dask cluster) find it there
    target, sep, cls = args.brdf.rpartition(":")
    spec = f"{Path(target).resolve()}:{cls}" if sep and target.endswith(".py") and Path(target).is_file() else args.brdf
    units = sweep_units(spec, axes, fixed, angles)
    # the first and last points built here: a bad name or value is one line before any work is sent
    for _, _, params in (units[0], units[-1]):
        load_brdf(spec, {**fixed, **params})
    session = execution_setup(args, {"command": "sweep", "brdf": args.brdf, "grid": args.grid,
                                            "param": sorted(args.param or []), "angles": angles})
    outcome = session.run([u for u, _, _ in units], "sweep")
    doc = sweep_document(args.brdf, axes, fixed, angles, outcome.by_id(), units,
                         {"backend": session.backend.to_dict(), "where": outcome.where, "worker_processes": len(outcome.workers),
                          "resumed": outcome.resumed, "seconds": outcome.seconds})
    from lightlab.report.sweep_page import render_sweep_page

    page = render_sweep_page(doc)  # built before anything is written: a failure leaves the last sweep as it was
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomically(out / "sweep.json", json.dumps(doc, indent=1) + "\n")
    write_text_atomically(out / "index.html", page)
    s = doc["summary"]
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        worst = next((p for p in doc["points"] if p["id"] == s["worst"]), None)
        print(f"lightlab sweep {args.brdf}: {s['points']} points; {s['gains']} gain energy, {s['conserving']} conserve, "
              f"{s['errors']} failed" + (f"; worst: max albedo {worst['max_albedo']:.6g} at θi = {worst['argmax_deg']:.3g}° "
                                         f"({worst['id'].partition(' ')[2]})" if worst else "") + f"; {out / 'index.html'}")
        for e in doc["errors"][:5]:
            print(f"  failed: {e['id'].partition(' ')[2]}: {e['error']}")
    return 0 if s["verdict"] == "conserving" else 1

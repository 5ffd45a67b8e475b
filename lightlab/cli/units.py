"""``lightlab units``: photometric and radiometric values: a scene's lights, one conversion
(``VALUE UNIT [--spectrum S]``), or the table of quantities. The arguments' text is parsed here;
the units, quantities and conversions are :mod:`lightlab.physics.photometry`'s."""

from __future__ import annotations

import argparse
import json
import re

from lightlab.cli.options import json_option
from lightlab.errors import LightlabError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("units", help="photometric and radiometric values: a scene's lights, a conversion, the table")
    p.add_argument("what", nargs="*", help="a scene file, or VALUE UNIT (e.g. 1 W, 100 cd, 50 lx)")
    p.add_argument("--spectrum", help="spectral shape of a conversion: 555nm, D65, A, 3000K or flat "
                   "(default: RGB white, assumed D65)")
    p.add_argument("--table", action="store_true", help="the table of radiometric and photometric quantities")
    json_option(p)
    p.set_defaults(func=run)


def _spectrum_arg(text: str):
    """``--spectrum``: ``555nm`` (a line), ``D65`` / ``A`` / ... (a CIE illuminant), ``3000K`` (a
    blackbody) or ``flat``."""
    from lightlab.physics.colour import Spectrum

    t = text.strip()
    try:
        if m := re.fullmatch(r"([0-9.]+(?:[eE][-+]?[0-9]+)?)\s*nm", t):
            return Spectrum.monochromatic(float(m.group(1)))
        if m := re.fullmatch(r"([0-9.]+(?:[eE][-+]?[0-9]+)?)\s*[Kk]", t):
            return Spectrum.blackbody(float(m.group(1)))
        if t.lower() == "flat":
            return Spectrum.constant(1.0)
        return Spectrum.illuminant(t)
    except ValueError as exc:
        raise LightlabError(f"--spectrum {text}: {exc} (give e.g. 555nm, D65, A, 3000K or flat)") from None


def run(args: argparse.Namespace) -> int:
    """Photometric and radiometric values: a scene's lights, one conversion, or the table of quantities."""
    from lightlab.physics import photometry

    if args.table and args.what:
        raise LightlabError(f"units: --table takes nothing else (got {' '.join(args.what)})")
    if args.spectrum and len(args.what) != 2:
        raise LightlabError("units: --spectrum shapes a conversion (VALUE UNIT); a scene's lights carry their own")
    if args.table or not args.what:
        rows = [q.to_dict() for q in photometry.QUANTITIES]
        if args.json:
            print(json.dumps(rows, indent=2))
        else:
            for q in photometry.QUANTITIES:
                print(f"{q.radiometric:<18} {q.symbol:<5} {q.unit:<11} <-> {q.photometric:<19} "
                      f"{q.photometric_symbol:<6} {q.photometric_unit}")
            print(f"K_m = {photometry.K_m:g} lm/W; an RGB light is taken as D65-white light: K_D65 = "
                  f"{photometry.K_D65:.4g} lm/W")
        return 0
    if len(args.what) == 1:
        try:
            float(args.what[0])
        except ValueError:
            return _units_scene(args)
        raise LightlabError(f"units: {args.what[0]}: give a unit too (e.g. 'lightlab units {args.what[0]} cd')")
    if len(args.what) != 2:
        raise LightlabError("units: give a scene file, or VALUE UNIT (e.g. 'lightlab units 1 W --spectrum 555nm')")
    text, unit = args.what
    try:
        value = float(text)
    except ValueError:
        raise LightlabError(f"units: {text!r} is not a number (give VALUE UNIT, e.g. 100 cd)") from None
    if not value == value or value in (float("inf"), float("-inf")):
        raise LightlabError(f"units: {text!r} must be a finite number")
    try:
        q = photometry.quantity(unit)
    except ValueError as exc:
        raise LightlabError(f"units: {exc}") from None
    radiometric = not photometry.is_photometric(unit)
    to = q.photometric_unit if radiometric else q.unit
    spectrum = _spectrum_arg(args.spectrum) if args.spectrum else None
    try:
        out = photometry.convert(value, unit, to, spectrum)
    except ValueError as exc:
        raise LightlabError(f"units: {exc}") from None
    efficacy = (photometry.luminous_efficacy(spectrum) if spectrum is not None else photometry.K_D65)
    basis = f"spectrum {spectrum.label}" if spectrum is not None else "no spectrum: RGB white, assumed D65"
    doc = {"value": value, "unit": unit, "quantity": q.radiometric if radiometric else q.photometric,
           "converted": out, "converted_unit": to, "converted_quantity": q.photometric if radiometric else q.radiometric,
           "basis": basis, "luminous_efficacy_lm_per_W": efficacy}
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(f"{value:g} {unit} ({doc['quantity']}) = {out:.6g} {to} ({doc['converted_quantity']}); {basis}, "
              f"luminous efficacy {efficacy:.6g} lm/W")
    return 0


def _units_scene(args: argparse.Namespace) -> int:
    from lightlab.checks.colour_values import colour_items, colourless_surfaces, photometry_rows
    from lightlab.scene import load_scene

    scene = load_scene(args.what[0])
    rows = photometry_rows(scene)
    items = colour_items(scene)
    if args.json:
        colourless = colourless_surfaces(scene)  # surfaces with a user BRDF: no kd colour
        print(json.dumps({"scene": scene.name, "photometry": rows, "colours": items}
                         | ({"no_colour": [e["why"] for e in colourless]} if colourless else {}), indent=2))
        return 0
    if not rows:
        print(f"{scene.name}: no lights")
    for light in rows:
        print(f"{scene.name}: {light['light']}")
        for r in light["rows"]:
            print(f"  {r['quantity']:<18} {r['radiometric']:>12.6g} {r['radiometric_unit']:<11} "
                  f"{r['photometric']:>12.6g} {r['photometric_unit']:<7} ({r['basis']})")
    for it in items:
        where = "inside sRGB" if it["inside_srgb"] else f"OUTSIDE sRGB by {it['distance_xy']:.3g} in xy (not clipped)"
        xy = "black" if it["xy"] is None else f"xy ({it['xy'][0]:.4f}, {it['xy'][1]:.4f})"
        print(f"  colour {it['element']}: {it['label']}: {xy}, {where}")
    for entry in colourless_surfaces(scene):
        print(f"  no colour: {entry['why']}")
    return 0

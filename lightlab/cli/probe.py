"""``lightlab probe``: irradiance and radiance (and their photometric values) at a scene's probes."""

from __future__ import annotations

import argparse
import json
import sys

from lightlab.cli.options import SCENE_HELP, json_option, mitsuba_options, mitsuba_setup, positive_int
from lightlab.errors import LightlabError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("probe", help="irradiance and radiance at the scene's probes")
    p.add_argument("scene", help=SCENE_HELP)
    json_option(p)
    p.add_argument("--renderer", choices=("lightlab", "mitsuba"), default="lightlab", help="which renderer")
    p.add_argument("--spp", type=positive_int, help="Mitsuba samples for stochastic probes (default 65536)")
    mitsuba_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Print every probe's irradiance E and radiance L, with illuminance E_v and luminance L_v
    (:func:`lightlab.physics.photometry.probe_photometry`)."""
    from lightlab.physics.photometry import probe_photometry
    from lightlab.render.products import probes_document
    from lightlab.render.renderer import Renderer
    from lightlab.scene import load_scene

    scene = load_scene(args.scene)
    if not scene.probes:
        raise LightlabError(f"{scene.path}: the scene has no [[probes]]")
    if args.renderer == "mitsuba":
        from lightlab.mitsuba_bridge.render import render_probes
        from lightlab.mitsuba_bridge.runtime import active_variant
        from lightlab.mitsuba_bridge.translate import Untranslatable

        mitsuba_setup(args)
        try:
            results = render_probes(scene, args.spp, variant=args.variant)
        except Untranslatable as exc:
            raise LightlabError(f"{scene.path}: no Mitsuba counterpart: {exc}") from None
        positions = {p.name: p for p in scene.probes}
        rows = [r.to_dict() | {"position": list(positions[r.name].position)} for r in results]
        doc = probes_document(scene, "mitsuba", rows, variant=active_variant())
    elif scene.is_spectral:
        from lightlab.physics.colour import rgb_to_xyz
        from lightlab.render.spectral import probe_spectral, scene_nodes

        results = probe_spectral(scene)
        rows = [r.to_dict() | {"E_xyz": rgb_to_xyz(r.E).tolist(), "L_xyz": rgb_to_xyz(r.L).tolist()} for r in results]
        doc = probes_document(scene, "lightlab", rows, spectral={"nodes": len(scene_nodes(scene)),
                                                                  "step_nm": scene.spectral_step})
    else:
        results = Renderer(scene).probes()
        doc = probes_document(scene, "lightlab", [r.to_dict() for r in results])
    photometric, basis = probe_photometry([(r.E, r.L) for r in results], scene.is_spectral)
    big = sys.float_info.max
    for row, (Ev, Lv) in zip(doc["probes"], photometric):
        row.update({"E_v_lx": Ev, "L_v_cd_per_m2": Lv})
        if big in (Ev, Lv):
            row["overflow"] = True  # a photometric value beyond the float range, capped at the largest float
    doc["photometric_basis"] = basis
    if scene.is_spectral:
        doc["units"] = {"E": "W/(m^2 nm), relative XYZ as linear RGB (a flat spectrum of E has Y = E)",
                        "L": "W/(m^2 sr nm), likewise", "E_v": "lx", "L_v": "cd/m^2"}
    else:
        doc["units"] = dict(doc["units"], E_v="lx", L_v="cd/m^2")
    if args.json:
        print(json.dumps(doc, indent=2))
        return 0
    width = max(len(r.name) for r in results)
    if scene.is_spectral:
        print(f"{scene.name} ({doc['renderer']}): E in W/(m^2 nm), L in W/(m^2 sr nm): linear RGB of the relative "
              "XYZ (Mitsuba's matrix; a flat spectrum of value E has Y = E); E_v in lx, L_v in cd/m^2")
    else:
        print(f"{scene.name} ({doc['renderer']}): E in W/m^2, L in W/(m^2 sr), RGB; E_v in lx, L_v in cd/m^2 ({basis})")
    for r, (Ev, Lv) in zip(results, photometric):
        E = " ".join(f"{v:.9g}" for v in r.E)
        L = " ".join(f"{v:.9g}" for v in r.L)
        print(f"  {r.name:<{width}}  E = [{E}]  L = [{L}]  E_v = {Ev:.6g}  L_v = {Lv:.6g}")
    return 0

"""``lightlab compare``: lightlab against Mitsuba on one scene (verdict, figures, optional EXRs)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lightlab.cli.options import REFS_HELP, SCENE_HELP, json_option, mitsuba_options, mitsuba_setup, positive_int
from lightlab.errors import LightlabError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("compare", help="compare lightlab with Mitsuba on a scene")
    p.add_argument("scene", help=SCENE_HELP)
    json_option(p)
    p.add_argument("--out", help="folder for lightlab/mitsuba/difference/z-score EXRs")
    p.add_argument("--refresh", action="store_true", help="re-render the references even when fresh")
    p.add_argument("--spp", type=positive_int, help="reference samples per pixel when one is rendered")
    p.add_argument("--refs", help=REFS_HELP)
    mitsuba_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """lightlab against Mitsuba on one scene: verdict and figures; exit 0 pass, 1 fail."""
    from lightlab.checks.validation import validate_scene
    from lightlab.scene import load_scene

    scene = load_scene(args.scene)
    out = Path(args.out) if args.out else None
    if out is not None and not out.parent.is_dir():
        raise LightlabError(f"--out {out}: folder {out.parent} does not exist")
    mitsuba_setup(args)
    result = validate_scene(scene, refresh=args.refresh, spp=args.spp, refs=args.refs, variant=args.variant)
    if out is not None:
        _write_comparison_images(scene, result, out)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        if result.analytic_only:
            print(f"{scene.name}: ANALYTIC ONLY, nothing compared: {result.analytic_only} "
                  "(its checks run in 'lightlab report')")
        else:
            print(f"{scene.name}: {'PASS' if result.passed else 'FAIL'}")
        for note in result.notes:
            print(f"  note: {note}")
        for r in result.images:
            print(f"  image [{r.camera}] {r.comparison.summary()}; reference {r.reference_status}")
            for t in r.comparison.tests:
                print(f"    {'pass' if t.passed else 'FAIL'} {t.name}: {t.description}")
        if result.probes:
            worst = max(result.probes, key=lambda p: p.ratio)
            failed = [p for p in result.probes if not p.passed]
            print(f"  probes: {len(result.probes) - len(failed)}/{len(result.probes)} pass "
                  f"(worst: {worst.name} {worst.quantity}, relative error {worst.rel_error:.2e}, "
                  f"{worst.ratio:.2f} of the allowed; {worst.method}); "
                  f"reference {result.probe_reference_status}")
            for p in failed:
                print(f"    FAIL {p.name} {p.quantity}: lightlab {p.test} vs Mitsuba {p.reference} "
                      f"(relative error {p.rel_error:.2e}{'' if p.z is None else f', z {p.z:.1f}'})")
    return 0 if result.passed else 1


def _write_comparison_images(scene, result, out: Path) -> None:
    from lightlab.io.exr import write_exr

    try:
        out.mkdir(exist_ok=True)
    except OSError as exc:
        raise LightlabError(f"--out {out}: cannot create: {exc.strerror}") from None
    for r in result.images:
        stem = f"{scene.name}-{r.camera}".replace(" ", "_").replace("=", "")
        meta = {"lightlab_scene": scene.name, "lightlab_camera": r.camera}
        write_exr(out / f"{stem}.lightlab.exr", r.lightlab, meta)
        write_exr(out / f"{stem}.mitsuba.exr", r.mitsuba, meta)
        write_exr(out / f"{stem}.diff.exr", r.comparison.diff, meta | {"lightlab_content": "lightlab - mitsuba, RGB"})
        write_exr(out / f"{stem}.z.exr", r.comparison.z, meta | {"lightlab_content": "signed z-score, XYZ"})
        print(f"{out / stem}.{{lightlab,mitsuba,diff,z}}.exr", file=sys.stderr)

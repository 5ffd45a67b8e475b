"""``lightlab reference``: (re)generate the Mitsuba references (images and probes) of scenes."""

from __future__ import annotations

import argparse

from lightlab.cli.options import REFS_HELP, mitsuba_options, mitsuba_setup, positive_int
from lightlab.errors import LightlabError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("reference", help="(re)generate Mitsuba references of scenes")
    p.add_argument("scenes", nargs="*", help="scene files or reference scene names")
    p.add_argument("--all", action="store_true", help="every reference scene")
    p.add_argument("--spp", type=positive_int, help="samples per pixel (default: chosen for 0.5%% standard error)")
    p.add_argument("--refs", help=REFS_HELP)
    mitsuba_options(p)
    p.set_defaults(func=run)


def _scene_list(args: argparse.Namespace) -> list:
    from lightlab.scene import load_scene, reference_scene_paths

    if getattr(args, "all", False):
        if args.scenes:
            raise LightlabError("give scene names or --all, not both")
        return [load_scene(p) for p in reference_scene_paths()]
    if not args.scenes:
        raise LightlabError("name at least one scene (or --all)")
    return [load_scene(s) for s in args.scenes]


def run(args: argparse.Namespace) -> int:
    """Regenerate Mitsuba references (images and probes) of the named scenes."""
    from lightlab.checks.validation import comparable_scene
    from lightlab.mitsuba_bridge.references import ensure_probe_reference, make_reference, scene_refs_dir
    from lightlab.mitsuba_bridge.translate import Untranslatable

    scenes = _scene_list(args)
    mitsuba_setup(args)
    for scene in scenes:
        comparable, _ = comparable_scene(scene)
        try:
            for camera in comparable.cameras:
                ref = make_reference(comparable, camera, args.spp, args.refs, args.variant)
                print(f"{ref.path}  ({ref.image.spp} spp, {ref.image.variant}, "
                      f"{ref.image.seconds + ref.image.first_pass_seconds:.2f} s; {ref.status})")
            if comparable.probes:
                _, meta, status = ensure_probe_reference(comparable, True, args.refs, args.variant)
                print(f"{scene_refs_dir(comparable, args.refs) / 'probes.json'}  ({len(comparable.probes)} probes, "
                      f"{meta['seconds']:.2f} s)")
        except Untranslatable as exc:
            print(f"{scene.name}: no Mitsuba reference: {exc}")
    return 0

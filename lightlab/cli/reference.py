"""``lightlab reference``: (re)generate the Mitsuba references (images and probes) of scenes."""

from __future__ import annotations

import argparse

from lightlab.cli.options import REFS_HELP, execution_options, execution_setup, mitsuba_options, mitsuba_setup, positive_int
from lightlab.errors import LightlabError


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("reference", help="(re)generate Mitsuba references of scenes")
    p.add_argument("scenes", nargs="*", help="scene files or reference scene names")
    p.add_argument("--all", action="store_true", help="every reference scene")
    p.add_argument("--spp", type=positive_int, help="samples per pixel (default: chosen for 0.5%% standard error)")
    p.add_argument("--refs", help=REFS_HELP)
    mitsuba_options(p)
    execution_options(p)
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
    """Regenerate Mitsuba references (images and probes) of the named scenes: one unit of work per
    camera and one per scene's probes, rendered on the workers and written here, into the reference
    cache, when every unit has finished (an interrupted run leaves the cache as it was)."""
    from lightlab.checks.validation import comparable_scene
    from lightlab.execution import Unit
    from lightlab.scene.checks import mitsuba_counterpart_missing
    from lightlab.results.work import reference_unit, scene_source, store_references, worker_setup

    scenes = _scene_list(args)
    sources = [scene_source(str(s.path)) if s.path is not None else s.name for s in scenes]
    session = execution_setup(args, {"command": "reference", "scenes": sources, "spp": args.spp,
                                            "refs": args.refs, "variant": args.variant})
    mitsuba_setup(args)
    units, untranslatable = [], {}
    for i, (scene, source) in enumerate(zip(scenes, sources)):
        comparable, _ = comparable_scene(scene)
        missing = mitsuba_counterpart_missing(comparable)
        if missing:
            untranslatable[scene.name] = missing
            continue
        units += [Unit(f"reference/{i:03d} {scene.name}/{j:02d} {cam.name}", reference_unit,
                       (source, cam.name, args.spp, args.refs, args.variant)) for j, cam in enumerate(comparable.cameras)]
        if comparable.probes:
            units.append(Unit(f"reference/{i:03d} {scene.name}/99 probes", reference_unit,
                              (source, None, args.spp, args.refs, args.variant)))
    session.init = worker_setup(args.variant, session.threads_per_worker(), True)
    outcome = session.run(units, "references")
    by_id = outcome.by_id()
    for i, (scene, source) in enumerate(zip(scenes, sources)):
        if scene.name in untranslatable:
            print(f"{scene.name}: no Mitsuba reference: {untranslatable[scene.name]}")
            continue
        comparable, _ = comparable_scene(scene)
        for u in units:
            if not u.id.startswith(f"reference/{i:03d} "):
                continue
            record = by_id[u.id]
            if "error" in record:
                print(f"{scene.name}/{u.id.rpartition(' ')[2]}: failed: {record['error']}")
            elif "untranslatable" in record["result"]:
                print(f"{scene.name}: no Mitsuba reference: {record['result']['untranslatable']}")
            else:
                (path,) = store_references(source, record["result"]["references"], args.refs)
                print(f"{path}  ({record['result']['line']})")
    return 1 if outcome.errors else 0

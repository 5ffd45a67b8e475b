"""``lightlab scenes``: the reference scenes and their checks."""

from __future__ import annotations

import argparse
import json

from lightlab.cli.options import json_option


def add_parser(subparsers) -> None:
    p = subparsers.add_parser("scenes", help="list the reference scenes and their checks")
    json_option(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """List the reference scenes with their checks."""
    from lightlab.scene import load_scene, reference_scene_paths

    rows = []
    for path in reference_scene_paths():
        scene = load_scene(path)
        rows.append({"name": scene.name, "file": path.name, "checks": list(scene.checks),
                     "cameras": len(scene.cameras), "probes": len(scene.probes),
                     "description": scene.description})
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    width = max(len(r["name"]) for r in rows) if rows else 10
    for r in rows:
        print(f"{r['name']:<{width}}  {', '.join(r['checks']):<34}  {r['description']}")
    return 0

"""
Command-line interface
======================

One subcommand per verb; each is a small function taking the parsed arguments and returning an
exit status. A user's mistake (:class:`lightlab.errors.LightlabError`) prints one line and exits
with status 2; ``--debug`` shows the traceback.

- ``lightlab doctor [--json] [--no-cache]``: the environment a validation run depends on.
- ``lightlab scenes [--json]``: the reference scenes and their checks.
- ``lightlab render SCENE [--out FILE.exr] [--spp N] [--camera NAME] [--renderer lightlab|mitsuba]
  [--dtype float64|float32]``: radiance images.
- ``lightlab probe SCENE [--json] [--renderer lightlab|mitsuba]``: irradiance and radiance at the
  scene's probes.
- ``lightlab reference SCENE... | --all [--spp N] [--refs DIR]``: (re)generate Mitsuba references.
- ``lightlab compare SCENE [--json] [--out DIR] [--refresh]``: lightlab against Mitsuba.
- ``lightlab energy BRDF [--param k=v ...] [--angles 0,30,60,89] [--json] [--dtype float64|float32]``:
  energy conservation.
- ``lightlab bench [--json] [--scenes a,b] [--budget N] [--seeds K] [--tiny]``: error against run time.
- ``lightlab stability [--json] [--no-mitsuba]``: stiff and extreme cases, lightlab and Mitsuba.
- ``lightlab units SCENE | VALUE UNIT [--spectrum S] | --table [--json]``: photometric values.
- ``lightlab report [--out DIR] [--scenes a,b] [--quick] [--refresh-references] [--from results.json]``:
  the validation report (results.json + a self-contained index.html).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence

from lightlab import __version__
from lightlab.errors import EXIT_BAD_INPUT, LightlabError

__all__ = ["main", "build_parser"]


def cmd_doctor(args: argparse.Namespace) -> int:
    """Print the environment; exit 0 when a Mitsuba variant is usable, 1 otherwise."""
    from lightlab.results.environment import format_environment, inspect_environment

    env = inspect_environment(use_cache=not args.no_cache)
    if args.json:
        print(json.dumps(env.to_dict(), indent=2))
    else:
        print(format_environment(env))
    if not env.ok:
        print(f"lightlab doctor: no usable Mitsuba variant. Fix: {env.fix}", file=sys.stderr)
    return 0 if env.ok else 1


def cmd_scenes(args: argparse.Namespace) -> int:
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


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _output_paths(scene, cameras, out: str | None) -> list:
    from pathlib import Path

    base = Path(out) if out else Path(f"{scene.name}.exr")
    if base.suffix.lower() != ".exr":
        raise LightlabError(f"--out {base}: must end in .exr")
    if not base.parent.is_dir():
        raise LightlabError(f"--out {base}: folder {base.parent} does not exist")
    if len(cameras) == 1:
        return [base]
    return [base.with_name(f"{base.stem}-{c.name.replace('=', '').replace(' ', '_')}.exr") for c in cameras]


def cmd_render(args: argparse.Namespace) -> int:
    """Render the scene's cameras to EXR (+ PNG preview) and print where they went."""
    from lightlab.progress import progress_bar
    from lightlab.render.products import image_metadata, write_image
    from lightlab.render.renderer import Renderer
    from lightlab.scene import load_scene

    scene = load_scene(args.scene)
    if not scene.cameras:
        raise LightlabError(f"{scene.path}: the scene has no [camera]; nothing to render (try 'lightlab probe')")
    cameras = scene.cameras
    if args.camera:
        cameras = tuple(c for c in cameras if c.name == args.camera)
        if not cameras:
            names = ", ".join(c.name for c in scene.cameras)
            raise LightlabError(f"--camera {args.camera}: no such camera in {scene.name} (cameras: {names})")
    paths = _output_paths(scene, cameras, args.out)
    if args.renderer == "mitsuba":
        if args.dtype is not None:
            raise LightlabError("--dtype: only for --renderer lightlab (Mitsuba's rgb variants compute in float32)")
        return _render_mitsuba(args, scene, cameras, paths)
    if scene.is_spectral:
        return _render_spectral(args, scene, cameras, paths)
    renderer = Renderer(scene, dtype=args.dtype or "float64")
    images = []
    for camera in cameras:
        with progress_bar(f"{scene.name} [{camera.name}]", camera.height) as update:
            images.append(renderer.render(camera, args.spp, progress=update))
    for camera, image, path in zip(cameras, images, paths):
        meta = image_metadata(scene, camera.name, "lightlab", image.spp, image.seconds, dtype=image.dtype)
        _warn_beyond_exr(path, image.radiance)
        exr, png = write_image(path, image.radiance, meta)
        print(f"{exr}  ({camera.width}x{camera.height}, {image.spp} footprint nodes/pixel, "
              f"{'' if image.dtype == 'float64' else image.dtype + ', '}{image.seconds:.2f} s; preview {png})")
        if image.overflow:
            print(f"lightlab: warning: {exr}: some radiance lies beyond {image.dtype}'s range (capped at its largest "
                  "float), or a scene value was clipped or flushed to 0 in it", file=sys.stderr)
    return 0


def _warn_beyond_exr(path, radiance) -> None:
    """One warning line when an image holds values the EXR (float32) cannot: they are stored as 3.4e38."""
    from lightlab.io.exr import beyond_float32

    n = beyond_float32(radiance)
    if n:
        print(f"lightlab: warning: {path}: {n} values lie beyond the EXR's float32 range (stored as 3.4e38; the "
              "float64 values are in memory only)", file=sys.stderr)


def _render_spectral(args: argparse.Namespace, scene, cameras, paths) -> int:
    """A spectral scene: its spectral terms rendered and integrated to XYZ (:mod:`lightlab.render.spectral`);
    the EXR holds linear RGB (Mitsuba's matrix) and the XYZ image beside it (``NAME.xyz.exr``)."""
    from lightlab.io.exr import write_exr
    from lightlab.progress import progress_bar
    from lightlab.render.products import image_metadata, write_image
    from lightlab.render.spectral import render_spectral

    if args.dtype not in (None, "float64"):
        raise LightlabError(f"--dtype {args.dtype}: spectral scenes render in float64 only")
    for camera, path in zip(cameras, paths):
        with progress_bar(f"{scene.name} [{camera.name}] spectral passes", 1) as update:
            image = render_spectral(scene, camera, args.spp, progress=update)
        meta = image_metadata(scene, camera.name, "lightlab", image.spp, image.seconds, spectral_method=image.method,
                              spectral_passes=image.passes, dtype="float64",
                              units="radiance W/(m^2 sr nm): linear RGB (Mitsuba's matrix) of the relative XYZ "
                                    "(a flat spectrum of that value has the same Y)")
        exr, png = write_image(path, image.radiance, meta)
        xyz = write_exr(path.with_suffix(".xyz.exr"), image.xyz, meta | {"lightlab_units": "CIE XYZ (relative: flat 1 -> Y = 1)"})
        print(f"{exr}  ({camera.width}x{camera.height}, spectral: {image.passes} pass{'es' if image.passes != 1 else ''} "
              f"of spectral terms, {image.spp} footprint nodes/pixel, "
              f"{image.seconds:.2f} s; XYZ {xyz}; preview {png})")
    return 0


def _mitsuba_setup(args: argparse.Namespace) -> None:
    from lightlab.mitsuba_bridge.runtime import mitsuba, set_threads

    mitsuba(getattr(args, "variant", None))
    if getattr(args, "threads", None):
        set_threads(args.threads)


def _render_mitsuba(args: argparse.Namespace, scene, cameras, paths) -> int:
    from lightlab.mitsuba_bridge.render import render_image
    from lightlab.mitsuba_bridge.translate import Untranslatable
    from lightlab.render.products import image_metadata, write_image

    _mitsuba_setup(args)
    images = []
    try:
        for camera in cameras:
            images.append(render_image(scene, camera, args.spp or camera.spp, variant=args.variant))
    except Untranslatable as exc:
        raise LightlabError(f"{scene.path}: no Mitsuba counterpart: {exc}") from None
    for camera, image, path in zip(cameras, images, paths):
        meta = image_metadata(scene, camera.name, "mitsuba", image.spp, image.seconds + image.first_pass_seconds,
                              variant=image.variant, seeds=",".join(map(str, image.seeds)))
        exr, png = write_image(path, image.mean, meta)
        print(f"{exr}  ({camera.width}x{camera.height}, {image.spp} spp, {image.variant}, "
              f"{image.seconds + image.first_pass_seconds:.2f} s; preview {png})")
    return 0


def cmd_probe(args: argparse.Namespace) -> int:
    """Print every probe's irradiance E and radiance L."""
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

        _mitsuba_setup(args)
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
    photometric, basis = _probe_photometry(scene, results)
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


def _probe_photometry(scene, results) -> tuple[list[tuple[float, float]], str]:
    """Illuminance (lx) and luminance (cd/m^2) of each probe: exact for spectral scenes (K_m times the
    integral of the spectrum against ybar), under the D65-white assumption for RGB ones."""
    import numpy as np

    from lightlab.physics import photometry

    big = float(np.finfo(float).max)

    def capped(x: float) -> float:  # beyond the float range: the largest float, like every lightlab value
        return min(x, big) if x == x else big

    with np.errstate(over="ignore", invalid="ignore"):
        if scene.is_spectral:
            from lightlab.physics.colour import Y_NORMALISATION
            from lightlab.physics.colour import rgb_to_xyz

            k = photometry.K_m * Y_NORMALISATION
            return [(capped(k * float(rgb_to_xyz(r.E)[1])), capped(k * float(rgb_to_xyz(r.L)[1]))) for r in results], \
                "spectral: K_m integral(ybar) Y"
        return [(capped(float(photometry.luminous_from_rgb(r.E))), capped(float(photometry.luminous_from_rgb(r.L))))
                for r in results], "RGB, assumed D65 white"


def _scene_list(args: argparse.Namespace) -> list:
    from lightlab.scene import load_scene, reference_scene_paths

    if getattr(args, "all", False):
        if args.scenes:
            raise LightlabError("give scene names or --all, not both")
        return [load_scene(p) for p in reference_scene_paths()]
    if not args.scenes:
        raise LightlabError("name at least one scene (or --all)")
    return [load_scene(s) for s in args.scenes]


def cmd_reference(args: argparse.Namespace) -> int:
    """Regenerate Mitsuba references (images and probes) of the named scenes."""
    from lightlab.mitsuba_bridge.references import ensure_probe_reference, make_reference, refs_dir
    from lightlab.mitsuba_bridge.translate import Untranslatable
    from lightlab.checks.validation import comparable_scene

    scenes = _scene_list(args)
    _mitsuba_setup(args)
    for scene in scenes:
        comparable, _ = comparable_scene(scene)
        try:
            for camera in comparable.cameras:
                ref = make_reference(comparable, camera, args.spp, refs_dir(args.refs), args.variant)
                print(f"{ref.path}  ({ref.image.spp} spp, {ref.image.variant}, "
                      f"{ref.image.seconds + ref.image.first_pass_seconds:.2f} s; {ref.status})")
            if comparable.probes:
                _, meta, status = ensure_probe_reference(comparable, True, refs_dir(args.refs), args.variant)
                print(f"{refs_dir(args.refs) / scene.name / 'probes.json'}  ({len(comparable.probes)} probes, "
                      f"{meta['seconds']:.2f} s)")
        except Untranslatable as exc:
            print(f"{scene.name}: no Mitsuba reference: {exc}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """lightlab against Mitsuba on one scene: verdict and figures; exit 0 pass, 1 fail."""
    from pathlib import Path

    from lightlab.mitsuba_bridge.references import refs_dir
    from lightlab.scene import load_scene
    from lightlab.checks.validation import validate_scene

    scene = load_scene(args.scene)
    out = Path(args.out) if args.out else None
    if out is not None and not out.parent.is_dir():
        raise LightlabError(f"--out {out}: folder {out.parent} does not exist")
    _mitsuba_setup(args)
    result = validate_scene(scene, refresh=args.refresh, spp=args.spp, refs=refs_dir(args.refs), variant=args.variant)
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


def _write_comparison_images(scene, result, out) -> None:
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


def cmd_report(args: argparse.Namespace) -> int:
    """Measure (results.json), then publish (index.html); exit 0 all pass, 1 any fails."""
    import shutil
    import tempfile
    from pathlib import Path

    from lightlab.results import read_results, write_results

    out = Path(args.out).resolve()
    parent = out.parent
    if out == parent or not out.name:
        raise LightlabError(f"--out {args.out}: name a report folder to create or replace (e.g. reports/latest)")
    if not parent.is_dir():
        raise LightlabError(f"--out {args.out}: folder {parent} does not exist")
    if out.exists() and not out.is_dir():
        raise LightlabError(f"--out {args.out}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "results.json").exists():
        raise LightlabError(f"--out {args.out}: an existing folder that is not a lightlab report (no results.json); "
                            "choose another")
    if args.from_results:
        doc = read_results(args.from_results)  # validated: its summary is the one its records give
        source = Path(args.from_results).resolve().parent
    else:
        doc = None
        source = None
    try:
        work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=parent))
    except OSError as exc:
        raise LightlabError(f"--out {out}: cannot write in {parent}: {exc.strerror}") from None
    try:
        if doc is None:
            from lightlab.results.measure import run_suite

            scenes = [s for s in args.scenes.split(",") if s] if args.scenes else None
            if args.threads:
                from lightlab.mitsuba_bridge.runtime import set_threads

                set_threads(args.threads)
            doc = run_suite(work, scenes, quick=args.quick, refresh=args.refresh_references, variant=args.variant,
                            bench=True if args.bench else None)
            doc["options"]["threads"] = args.threads
        elif (source / "artefacts").is_dir():
            shutil.copytree(source / "artefacts", work / "artefacts")
        write_results(work / "results.json", doc)
        from lightlab.report import build_page

        build_page(doc, work)
        # publish: the previous report moves aside, the new one takes its place
        if out.exists():
            previous = out.with_name(out.name + ".previous") if out.name != "latest" else out.with_name("previous")
            if previous.exists():
                shutil.rmtree(previous)
            out.rename(previous)
        work.rename(out)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    from lightlab.checks.summary import exit_status, summary_line

    print(f"lightlab report: {summary_line(doc['summary'])}; {out / 'index.html'}")
    return exit_status(doc["summary"])


def _dtype_name(text: str) -> str:
    """``--dtype``: float64 or float32 (the precision of lightlab's computation)."""
    if text not in ("float64", "float32"):
        raise argparse.ArgumentTypeError(f"must be float64 or float32, got {text!r}")
    return text


def _parse_params(items: list[str] | None) -> dict[str, str]:
    params: dict[str, str] = {}
    for item in items or []:
        if "=" not in item:
            raise LightlabError(f"--param {item}: expected name=value")
        name, value = item.split("=", 1)
        name = name.strip()
        if not name:
            raise LightlabError(f"--param {item}: empty parameter name")
        params[name] = value.strip()
    return params


def _parse_angles(text: str | None) -> list[float] | None:
    import math

    if text is None:
        return None
    angles = []
    for part in text.split(","):
        try:
            a = float(part)
        except ValueError:
            raise LightlabError(f"--angles {text}: {part!r} is not a number") from None
        if not math.isfinite(a) or not 0.0 <= a < 90.0:
            raise LightlabError(f"--angles {text}: {part!r} is not an incidence angle in [0, 90) degrees")
        angles.append(a)
    return angles


def cmd_energy(args: argparse.Namespace) -> int:
    """Energy conservation of a BRDF: albedo per angle, reciprocity, positivity, verdict."""
    from lightlab.physics.brdfs.user import load_brdf
    from lightlab.checks.energy.engine import analyse_brdf

    brdf = load_brdf(args.brdf, _parse_params(args.param))
    report = analyse_brdf(brdf, angles_deg=_parse_angles(args.angles), dtype=args.dtype)
    doc = report.to_dict()
    if args.furnace:
        from lightlab.checks.furnace import white_furnace

        _mitsuba_setup(args)
        doc["white_furnace"] = [r.to_dict() for r in white_furnace(brdf, spp=args.furnace_spp, variant=args.variant)]
    if args.html:
        from pathlib import Path

        from lightlab.report import build_energy_page

        build_energy_page(doc, Path(args.html))
    if args.json:
        print(json.dumps(doc, indent=2))
    else:
        print(report.summary())
        for r in doc.get("white_furnace", []):
            print(f"  white furnace (Mitsuba path tracer, {r['spp']} spp) at {r['theta_deg']:g} deg: "
                  f"{r['mitsuba']:.5f} +- {r['standard_error']:.1e} vs lightlab {r['lightlab']:.5f} "
                  f"(z {r['z']:+.2f}: {'agrees' if r['passed'] else 'DISAGREES'})")
    furnace_ok = all(r["passed"] for r in doc.get("white_furnace", []))
    if not furnace_ok:
        return 1
    return 0 if doc["verdict"] == "conserving" else 1


def cmd_audit_mitsuba(args: argparse.Namespace) -> int:
    """Mitsuba's BSDFs: mean sample weight against lightlab's quadrature of their eval."""
    from lightlab.checks.audit import audit

    _mitsuba_setup(args)
    rows = audit(samples=args.samples)
    if args.json:
        print(json.dumps([r.to_dict() for r in rows], indent=2))
    else:
        print(f"{'BSDF':<42} {'theta':>5} {'quadrature':>12} {'sample mean':>12} {'z':>7}  verdict")
        for r in rows:
            verdict = "consistent" if r.consistent else "SAMPLING AND EVAL DISAGREE"
            print(f"{r.bsdf:<42} {r.theta_deg:5.1f} {r.quadrature:12.7f} {r.sample_mean:12.7f} {r.z:7.2f}  {verdict}")
    return 0 if all(r.consistent for r in rows) else 1


BENCH_SCENES = "lambert_sphere,radiance_invariance,spotlight,area_light,phong_vs_blinn,fog_exponential"
"""The image scenes ``lightlab bench`` measures by default (the two slowest lightlab scenes left out)."""


def cmd_bench(args: argparse.Namespace) -> int:
    """Error against run time for both renderers and the energy table (a benchmark, prints figures)."""
    from lightlab.results.bench import main_lines, run_bench
    from lightlab.progress import progress_bar
    from lightlab.results import jsonable

    scenes = [s for s in (args.scenes or BENCH_SCENES).split(",") if s]
    _mitsuba_setup(args)
    with progress_bar("bench", 1) as update:
        result = run_bench(scenes=None if args.tiny and not args.scenes else scenes, budget_spp=args.budget,
                           seeds=args.seeds,
                           tiny=args.tiny, progress=update, variant=args.variant, threads=args.threads)
    if args.json:
        print(json.dumps(jsonable(result), indent=1))
    else:
        for line in main_lines(result):
            print(line)
    return 0


def _spectrum_arg(text: str):
    """``--spectrum``: ``555nm`` (a line), ``D65`` / ``A`` / ... (a CIE illuminant), ``3000K`` (a
    blackbody) or ``flat``."""
    import re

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


def cmd_units(args: argparse.Namespace) -> int:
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
    from lightlab.scene import load_scene
    from lightlab.checks.colour_values import colour_items, photometry_rows

    scene = load_scene(args.what[0])
    rows = photometry_rows(scene)
    items = colour_items(scene)
    if args.json:
        print(json.dumps({"scene": scene.name, "photometry": rows, "colours": items}, indent=2))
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
    return 0


def cmd_stability(args: argparse.Namespace) -> int:
    """The extreme-case suite: lightlab (float64) and Mitsuba (float32) against high-precision truths."""
    from lightlab.results import jsonable
    from lightlab.checks.stability import run_stability, summary_lines

    if not args.no_mitsuba:
        _mitsuba_setup(args)
    result = run_stability(with_mitsuba=not args.no_mitsuba)
    if args.json:
        print(json.dumps(jsonable(result), indent=1))
    else:
        for line in summary_lines(result):
            print(line)
    bad = [c for c in result["cases"] if c.get("verdict") == "fail"]  # "data" is a finding, not a failure
    return 0 if not bad else 1


def cmd_selftest(args: argparse.Namespace) -> int:
    """Plant every fault of the matrix and measure each check's smallest detected error; exit 0 when
    every planted fault is detected and every unperturbed case passes."""
    from lightlab.checks.selftest import selftest, selftest_lines
    from lightlab.results.environment import inspect_environment
    from lightlab.results import jsonable

    with_mitsuba = not args.no_mitsuba and inspect_environment().ok
    if with_mitsuba:
        _mitsuba_setup(args)
    scenes = None
    if args.scenes:
        from lightlab.scene import load_scene

        scenes = [load_scene(s) for s in args.scenes.split(",") if s]  # a bad name is one line, exit 2
    doc = selftest(with_mitsuba=with_mitsuba, scenes=scenes)
    if args.json:
        print(json.dumps(jsonable(doc), indent=1))
    else:
        for line in selftest_lines(doc):
            print(line)
    complete = scenes is not None or not doc["summary"]["checks_without"]  # the whole matrix covers every check
    return 0 if all(r["detected"] for r in doc["faults"]) and complete else 1


def _mitsuba_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--variant", help="Mitsuba variant (default: llvm_ad_rgb when usable, else scalar_rgb; "
                   "llvm_ad_spectral / scalar_spectral for spectral scenes)")
    p.add_argument("--threads", type=_positive_int, help="Dr.Jit worker threads (default: the CPU count)")


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad argument as one line (exit status 2)."""

    def error(self, message: str) -> None:  # type: ignore[override]
        # main() prints "lightlab: error: ..."; name the subcommand once, not the program twice
        command = self.prog.removeprefix("lightlab").strip()
        raise LightlabError(f"{command}: {message}" if command else message)


def build_parser() -> argparse.ArgumentParser:
    """The ``lightlab`` argument parser with every subcommand."""
    parser = _Parser(prog="lightlab", description="Physically based validation of lighting models.")
    parser.add_argument("--version", action="version", version=f"lightlab {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks for errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    p = sub.add_parser("doctor", help="check the environment (Mitsuba variants, libLLVM)")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--no-cache", action="store_true", help="probe the LLVM backend again")
    p.set_defaults(func=cmd_doctor)

    p = sub.add_parser("scenes", help="list the reference scenes and their checks")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.set_defaults(func=cmd_scenes)

    p = sub.add_parser("render", help="render a scene's cameras to EXR (and a PNG preview)")
    p.add_argument("scene", help="a scene file, or the name of a reference scene")
    p.add_argument("--out", help="output .exr (default: SCENE.exr here; -CAMERA is appended per camera when there are several)")
    p.add_argument("--spp", type=_positive_int, help="pixel-footprint samples (default: the camera's)")
    p.add_argument("--camera", help="render only the camera of this name")
    p.add_argument("--renderer", choices=("lightlab", "mitsuba"), default="lightlab", help="which renderer")
    p.add_argument("--dtype", type=_dtype_name, metavar="float64|float32",
                   help="precision of the lightlab renderer's computation (default float64)")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_render)

    p = sub.add_parser("probe", help="irradiance and radiance at the scene's probes")
    p.add_argument("scene", help="a scene file, or the name of a reference scene")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--renderer", choices=("lightlab", "mitsuba"), default="lightlab", help="which renderer")
    p.add_argument("--spp", type=_positive_int, help="Mitsuba samples for stochastic probes (default 65536)")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_probe)

    p = sub.add_parser("reference", help="(re)generate Mitsuba references of scenes")
    p.add_argument("scenes", nargs="*", help="scene files or reference scene names")
    p.add_argument("--all", action="store_true", help="every reference scene")
    p.add_argument("--spp", type=_positive_int, help="samples per pixel (default: chosen for 0.5%% standard error)")
    p.add_argument("--refs", help="reference folder (default: reference_scenes/refs, or $LIGHTLAB_REFS_DIR)")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_reference)

    p = sub.add_parser("compare", help="compare lightlab with Mitsuba on a scene")
    p.add_argument("scene", help="a scene file, or the name of a reference scene")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--out", help="folder for lightlab/mitsuba/difference/z-score EXRs")
    p.add_argument("--refresh", action="store_true", help="re-render the references even when fresh")
    p.add_argument("--spp", type=_positive_int, help="reference samples per pixel when one is rendered")
    p.add_argument("--refs", help="reference folder (default: reference_scenes/refs, or $LIGHTLAB_REFS_DIR)")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_compare)

    p = sub.add_parser("energy", help="energy conservation of a BRDF (built-in or your own)")
    p.add_argument("brdf", help="a built-in name (lambert, phong, modified-phong, blinn-phong, normalized-blinn-phong, "
                   "blinn-phong-exact, beckmann) or path/to/file.py:ClassName or package.module:ClassName")
    p.add_argument("--param", action="append", metavar="NAME=VALUE", help="a BRDF parameter (repeatable)")
    p.add_argument("--angles", help="incidence angles in degrees, comma-separated (default: a dense sweep)")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--html", help="also write a small HTML page with the albedo curve")
    p.add_argument("--furnace", action="store_true", help="also render the BRDF in Mitsuba's white furnace")
    p.add_argument("--furnace-spp", type=_positive_int, default=65536, help="white-furnace samples per angle")
    p.add_argument("--dtype", type=_dtype_name, default="float64", metavar="float64|float32",
                   help="precision of the quadrature (default float64)")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_energy)

    p = sub.add_parser("audit-mitsuba", help="Mitsuba's BSDFs: sample weights against the quadrature of eval")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--samples", type=_positive_int, default=1_000_000, help="sample-weight draws per case")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_audit_mitsuba)

    p = sub.add_parser("bench", help="benchmark: error against run time, lightlab vs Mitsuba")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--scenes", help=f"comma-separated scenes (default: {BENCH_SCENES})")
    p.add_argument("--budget", type=_positive_int, default=4096, help="largest Mitsuba spp of the sweep")
    p.add_argument("--seeds", type=_positive_int, default=3, help="independent Mitsuba seeds per spp")
    p.add_argument("--tiny", action="store_true", help="a tiny budget (seconds): checks that it runs")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_bench)

    p = sub.add_parser("units", help="photometric and radiometric values: a scene's lights, a conversion, the table")
    p.add_argument("what", nargs="*", help="a scene file, or VALUE UNIT (e.g. 1 W, 100 cd, 50 lx)")
    p.add_argument("--spectrum", help="spectral shape of a conversion: 555nm, D65, A, 3000K or flat "
                   "(default: RGB white, assumed D65)")
    p.add_argument("--table", action="store_true", help="the table of radiometric and photometric quantities")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.set_defaults(func=cmd_units)

    p = sub.add_parser("stability", help="numerical stability on stiff and extreme cases")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--no-mitsuba", action="store_true", help="lightlab's cases only")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_stability)

    p = sub.add_parser("selftest", help="plant faults in what each check judges: every verdict must flip; "
                       "the smallest error each check detects")
    p.add_argument("--json", action="store_true", help="emit JSON")
    p.add_argument("--scenes", help="comma-separated scene names or files (default: every RGB reference scene); "
                   "faults are planted in the reference scenes among them, sensitivity is measured on all")
    p.add_argument("--no-mitsuba", action="store_true", help="lightlab's records only (Mitsuba faults not evaluated)")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_selftest)

    p = sub.add_parser("report", help="the validation report: every scene, Mitsuba and energy")
    p.add_argument("--out", default="reports/latest", help="report folder (default reports/latest; the previous "
                   "report is kept beside it as reports/previous)")
    p.add_argument("--scenes", help="comma-separated scene names or files (default: all reference scenes)")
    p.add_argument("--quick", action="store_true", help="cached references and a small energy table")
    p.add_argument("--refresh-references", action="store_true", help="re-render every Mitsuba reference")
    p.add_argument("--from", dest="from_results", help="rebuild the page from an existing results.json")
    p.add_argument("--bench", action="store_true", help="measure error against run time also with --quick "
                   "(full runs always do)")
    _mitsuba_options(p)
    p.set_defaults(func=cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``lightlab`` command; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        func: Callable[[argparse.Namespace], int] | None = getattr(args, "func", None)
        if func is None:
            parser.print_help(sys.stderr)
            return EXIT_BAD_INPUT
        return func(args)
    except LightlabError as exc:
        if debug:
            raise
        print(f"lightlab: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("lightlab: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. '| head'): not an error of ours; silence the flush at exit
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0

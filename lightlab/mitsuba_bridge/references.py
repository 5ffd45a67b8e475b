"""
Reference renders
=================

Mitsuba references of the reference scenes, cached on disk with their provenance so that a stale
one is never compared silently.

Layout (where: :func:`refs_dir`; ``LIGHTLAB_REFS_DIR`` or ``--refs`` moves it)::

    refs/<scene>/<camera>.mean.exr    mean radiance, linear RGB (float32)
    refs/<scene>/<camera>.xyz.exr     mean in CIE XYZ
    refs/<scene>/<camera>.var.exr     per-sample variance in XYZ (variance of the mean: / spp)
    refs/<scene>/probes.json          Mitsuba's probe values with their variances

Every file carries the provenance: scene content hash, bridge version, Mitsuba and Dr.Jit versions,
variant, spp, seeds and wall time. A reference is *stale* when the scene file (or a mesh it uses),
the translation (:data:`~lightlab.mitsuba_bridge.translate.BRIDGE_VERSION`) or the Mitsuba/Dr.Jit
version changed, or when fewer samples than asked for were used; stale references are regenerated.
A reference that cannot be read is an error naming the file (regenerate it with
``lightlab reference SCENE``).

The sample budget is chosen to reach a requested standard error (:data:`RELATIVE_ERROR` of the
pixel value, 95th percentile of lit pixels, from a 256-spp pilot), not hard-coded.

- :func:`refs_dir`, :func:`provenance`, :class:`Reference`, :func:`load_reference`,
  :func:`make_reference`, :func:`ensure_reference`, :func:`load_probe_reference`,
  :func:`ensure_probe_reference`.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lightlab.errors import LightlabError
from lightlab.io import write_text_atomically
from lightlab.io.exr import read_exr, write_exr
from lightlab.mitsuba_bridge import translate
from lightlab.mitsuba_bridge.render import MitsubaImage, MitsubaProbe, render_image, render_probes, spp_for_standard_error
from lightlab.mitsuba_bridge.runtime import active_variant, versions
from lightlab.mitsuba_bridge.variants import cache_dir
from lightlab.scene.loader import REFERENCE_SCENES_DIR
from lightlab.scene.schema import Camera, Scene

__all__ = ["refs_dir", "SHIPPED_REFS_DIR", "provenance", "Reference", "load_reference", "make_reference", "ensure_reference",
           "load_probe_reference", "ensure_probe_reference", "RELATIVE_ERROR", "MAX_SPP"]

RELATIVE_ERROR = 0.005
"""Target standard error of a reference pixel, relative to its value."""
MAX_SPP = 1 << 16
"""Upper bound of an automatically chosen budget."""
PILOT_SPP = 256


SHIPPED_REFS_DIR = REFERENCE_SCENES_DIR / "refs"
"""The shipped scenes' committed references (package data of ``lightlab.reference_scenes``)."""


def _installed(path: Path) -> bool:
    """Whether ``path`` lies inside an installation folder (site-packages, dist-packages)."""
    return any(part in ("site-packages", "dist-packages") for part in path.resolve().parts)


def _shipped_is_writable() -> bool:
    """Whether new references may be written beside the committed ones: a checkout (an editable
    install, or no install at all), not an installed package, and a folder this user may write."""
    folder = SHIPPED_REFS_DIR if SHIPPED_REFS_DIR.is_dir() else REFERENCE_SCENES_DIR
    return not _installed(folder) and os.access(folder, os.W_OK)


def refs_dir(override: str | Path | None = None) -> Path:
    """Where references are written, and read first.

    1. ``override`` (``--refs DIR``), else ``$LIGHTLAB_REFS_DIR``: the one folder references are read
       from and written to.
    2. Else, when lightlab runs from a checkout (an editable install: the shipped folder is
       writable and not inside a site-packages or dist-packages folder), the committed references
       themselves, :data:`SHIPPED_REFS_DIR` (``reference_scenes/refs``): a stale one is re-rendered
       in place and ``lightlab reference --all`` regenerates them there, for a commit.
    3. Else (an installed wheel) the user cache ``$XDG_CACHE_HOME/lightlab/refs`` (default
       ``~/.cache/lightlab/refs``; ``$LIGHTLAB_CACHE_DIR/refs`` when that is set): references of a
       user's scene, and re-renders of a shipped scene whose committed reference is stale, go there,
       never into site-packages.

    In cases 2 and 3 a reference is read from the first of this folder and :data:`SHIPPED_REFS_DIR`
    that holds a fresh one (:func:`_read_dirs`), so a shipped scene's committed reference is read from
    the installed package while it is fresh, and a re-rendered one in the cache wins from then on.

    Examples
    --------
    >>> refs_dir("elsewhere")
    PosixPath('elsewhere')
    """
    if override:
        return Path(override)
    if os.environ.get("LIGHTLAB_REFS_DIR"):
        return Path(os.environ["LIGHTLAB_REFS_DIR"])
    if _shipped_is_writable():
        return SHIPPED_REFS_DIR
    return cache_dir() / "refs"


def _read_dirs(root: str | Path | None) -> list[Path]:
    """The folders a reference is read from, in order (the first fresh one wins): :func:`refs_dir`,
    then the committed references unless a folder was chosen (``--refs``, ``$LIGHTLAB_REFS_DIR``).
    ``root`` equal to ``refs_dir()`` counts as not chosen (callers pass ``refs_dir(args.refs)``)."""
    write = refs_dir(root)
    chosen = bool(os.environ.get("LIGHTLAB_REFS_DIR")) or (
        bool(root) and os.path.abspath(root) != os.path.abspath(refs_dir()))
    if chosen or os.path.abspath(write) == os.path.abspath(SHIPPED_REFS_DIR):
        return [write]
    return [write, SHIPPED_REFS_DIR]


def provenance(scene: Scene) -> dict:
    """The fields that decide whether a reference is fresh."""
    v = versions()
    return {"scene": scene.name, "scene_hash": scene.content_hash, "bridge_version": translate.BRIDGE_VERSION,
            "mitsuba": v["mitsuba"], "drjit": v["drjit"]}


def _stale_reason(meta: dict, want: dict, spp: int | None) -> str | None:
    for key, value in want.items():
        got = meta.get(key)
        if str(got) != str(value):
            return f"{key} changed ({got} -> {value})"
    if spp is not None and int(meta.get("spp", 0)) < spp:
        return f"has {meta.get('spp')} spp, {spp} asked for"
    return None


class _Stale(Exception):
    """A cached reference that no longer fits its scene (raised by :func:`load_reference`)."""


@dataclass(frozen=True)
class Reference:
    """A cached or fresh Mitsuba reference of one camera."""

    image: MitsubaImage
    metadata: dict
    path: Path
    status: str
    """'cached' or 'rendered (<why>)'."""


def _files(folder: Path, camera: Camera) -> dict[str, Path]:
    stem = camera.name.replace("/", "_").replace(" ", "_")
    return {k: folder / f"{stem}.{k}.exr" for k in ("mean", "xyz", "var")}


def load_reference(scene: Scene, camera: Camera, root: Path | None = None) -> tuple[MitsubaImage, dict] | None:
    """The cached reference of ``camera``, or None when there is none: the first fresh one of the
    folders of :func:`_read_dirs`, else the first one found (stale: the caller judges).

    Raises
    ------
    LightlabError
        A reference file exists but cannot be read (corrupted, truncated, wrong size).
    """
    dirs = _read_dirs(root)
    if len(dirs) == 1:
        return _load_from(scene, camera, dirs[0] / scene.name)
    found, _ = _lookup(scene, camera, root, None)
    if found is not None:
        return found[0], found[1]
    for folder in dirs:
        try:
            loaded = _load_from(scene, camera, folder / scene.name)
        except _Stale:
            continue
        if loaded is not None:
            return loaded
    return None


def _lookup(scene: Scene, camera: Camera, root: Path | None, spp: int | None
            ) -> tuple[tuple[MitsubaImage, dict, Path] | None, tuple[str, dict | None] | None]:
    """The first fresh reference of the read folders as (image, metadata, folder), and the first
    stale one's reason and metadata (None when none was found)."""
    stale: tuple[str, dict | None] | None = None
    want = provenance(scene)
    for folder in _read_dirs(root):
        try:
            loaded = _load_from(scene, camera, folder / scene.name)
        except _Stale as why:
            stale = stale or (str(why), None)
            continue
        if loaded is None:
            continue
        image, meta = loaded
        reason = _stale_reason(meta, want, spp)
        if reason is None:
            return (image, meta, folder), stale
        stale = stale or (reason, meta)
    return None, stale


def _load_from(scene: Scene, camera: Camera, folder: Path) -> tuple[MitsubaImage, dict] | None:
    """The reference of ``camera`` in ``folder`` (refs/<scene>), or None."""
    files = _files(folder, camera)
    if not all(p.exists() for p in files.values()):
        return None
    arrays = {}
    meta: dict = {}
    for key, path in files.items():
        rgb, m = read_exr(path)
        if rgb.shape != (camera.height, camera.width, 3):
            if m.get("scene_hash") != scene.content_hash:
                # the scene changed (e.g. its camera's resolution): stale, not corrupted
                raise _Stale(f"resolution changed ({rgb.shape[1]}x{rgb.shape[0]} -> {camera.width}x{camera.height})")
            raise LightlabError(f"{path}: reference is {rgb.shape[1]}x{rgb.shape[0]}, the camera is "
                                f"{camera.width}x{camera.height}; regenerate it with 'lightlab reference {scene.name}'")
        if not np.all(np.isfinite(rgb)):
            raise LightlabError(f"{path}: reference holds NaN or Inf; regenerate it with 'lightlab reference {scene.name}'")
        arrays[key] = rgb.astype(np.float64)
        meta = m if key == "mean" else meta
    try:
        image = MitsubaImage(camera.name, arrays["mean"], arrays["xyz"], arrays["var"], int(meta["spp"]),
                             int(meta.get("pass_spp", 0)), tuple(json.loads(str(meta.get("seeds", "[]")))),
                             float(meta.get("seconds", 0.0)), float(meta.get("first_pass_seconds", 0.0)),
                             str(meta.get("variant", "")), int(meta.get("threads", 0)))
    except (KeyError, ValueError, TypeError) as exc:
        raise LightlabError(f"{files['mean']}: reference metadata is incomplete ({exc}); regenerate it with "
                            f"'lightlab reference {scene.name}'") from None
    return image, meta


def make_reference(scene: Scene, camera: Camera, spp: int | None = None, root: Path | None = None,
                   variant: str | None = None, seed: int = 0) -> Reference:
    """Render and store a reference; ``spp`` None chooses the budget from a pilot render."""
    why = "requested"
    if spp is None:
        pilot = render_image(scene, camera, PILOT_SPP, seed=10_000 + seed, variant=variant)
        spp = spp_for_standard_error(pilot, RELATIVE_ERROR, hi=MAX_SPP)
        why = f"budget {spp} spp for {RELATIVE_ERROR:g} relative standard error"
    t0 = time.perf_counter()
    image = render_image(scene, camera, spp, seed=seed, variant=variant)
    wall = time.perf_counter() - t0
    meta = provenance(scene) | {"camera": camera.name, "spp": image.spp, "pass_spp": image.pass_spp,
                                "seeds": json.dumps(list(image.seeds)), "seconds": image.seconds,
                                "first_pass_seconds": image.first_pass_seconds, "wall_seconds": wall,
                                "variant": image.variant, "threads": image.threads,
                                "units": "radiance W/(m^2 sr)"}
    folder = refs_dir(root) / scene.name
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LightlabError(f"{folder}: cannot create the reference folder: {exc.strerror}") from None
    files = _files(folder, camera)
    write_exr(files["xyz"], image.mean_xyz, meta | {"content": "mean XYZ"})
    write_exr(files["var"], image.var_xyz, meta | {"content": "per-sample variance XYZ"})
    write_exr(files["mean"], image.mean, meta | {"content": "mean RGB"})  # last: its presence completes the set
    return Reference(image, meta, files["mean"], f"rendered ({why})")


def ensure_reference(scene: Scene, camera: Camera, spp: int | None = None, refresh: bool = False,
                     root: Path | None = None, variant: str | None = None) -> Reference:
    """A fresh reference: a cached one whose provenance matches (the first of :func:`_read_dirs`),
    else a new one, written to :func:`refs_dir`."""
    if not refresh:
        found, stale = _lookup(scene, camera, root, spp)
        if found is not None:
            image, meta, folder = found
            return Reference(image, meta, _files(folder / scene.name, camera)["mean"], "cached")
        if stale is not None:
            reason, meta = stale
            budget = spp or (int(meta.get("spp", 0)) if meta else 0) or None
            ref = make_reference(scene, camera, budget, root, variant)
            return Reference(ref.image, ref.metadata, ref.path, f"rendered (stale: {reason})")
    return make_reference(scene, camera, spp, root, variant)


def _probe_path(scene: Scene, root: Path | None) -> Path:
    """Where a new probe reference is written."""
    return refs_dir(root) / scene.name / "probes.json"


def load_probe_reference(scene: Scene, root: Path | None = None, spp: int | None = None
                         ) -> tuple[list[dict], dict] | None:
    """Cached Mitsuba probe values and provenance, or None: the first fresh one of the folders of
    :func:`_read_dirs`, else the first one found (stale: the caller judges)."""
    first = None
    want = provenance(scene) if len(_read_dirs(root)) > 1 else None
    for folder in _read_dirs(root):
        loaded = _load_probes_from(scene, folder / scene.name / "probes.json")
        if loaded is not None:
            if want is None or _stale_reason(loaded[1], want, spp) is None:
                return loaded
            first = first or loaded
    return first


def _load_probes_from(scene: Scene, path: Path) -> tuple[list[dict], dict] | None:
    if not path.exists():
        return None
    try:
        doc = json.loads(path.read_text())
        return doc["probes"], doc["provenance"]
    except (ValueError, KeyError, OSError) as exc:
        raise LightlabError(f"{path}: unreadable probe reference ({exc}); regenerate it with "
                            f"'lightlab reference {scene.name}'") from None


def ensure_probe_reference(scene: Scene, refresh: bool = False, root: Path | None = None,
                           variant: str | None = None, spp: int | None = None) -> tuple[list[dict], dict, str]:
    """Mitsuba's probe values (cached when fresh), their provenance and 'cached' / 'rendered (...)'."""
    want = provenance(scene)
    status = "rendered (none cached)"
    if not refresh:
        loaded = load_probe_reference(scene, root, spp)
        if loaded is not None:
            probes, meta = loaded
            reason = _stale_reason(meta, want, spp)
            if reason is None:
                return probes, meta, "cached"
            status = f"rendered (stale: {reason})"
    else:
        status = "rendered (refresh asked)"
    t0 = time.perf_counter()
    results: list[MitsubaProbe] = render_probes(scene, spp, variant=variant)
    meta = want | {"spp": results[0].spp if results else 0, "seconds": time.perf_counter() - t0}
    meta["variant"] = active_variant()
    probes = [r.to_dict() for r in results]
    path = _probe_path(scene, root)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LightlabError(f"{path.parent}: cannot create the reference folder: {exc.strerror}") from None
    text = json.dumps({"provenance": meta, "probes": probes}, indent=1)

    write_text_atomically(path, text)
    return probes, meta, status

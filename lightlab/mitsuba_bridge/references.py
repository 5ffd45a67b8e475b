"""
Reference renders
=================

Mitsuba references of scenes, cached on disk with their provenance so that a stale one is never
compared silently.

Where (:func:`scene_refs_dir`; the root folder: :func:`refs_dir`)::

    <root>/<key>/<camera>.mean.exr    mean radiance, linear RGB (float32)
    <root>/<key>/<camera>.xyz.exr     mean in CIE XYZ
    <root>/<key>/<camera>.var.exr     per-sample variance in XYZ (variance of the mean: / spp)
    <root>/<key>/probes.json          Mitsuba's probe values with their variances

- A folder chosen with ``--refs DIR`` or ``$LIGHTLAB_REFS_DIR`` holds every scene's references,
  ``DIR/<scene name>/``, and is the only folder read.
- A shipped reference scene (its file lies in :data:`~lightlab.scene.loader.REFERENCE_SCENES_DIR`)
  uses its committed references, ``reference_scenes/refs/<scene name>/``, which a checkout
  re-renders in place (for a commit); an installed package writes its re-renders to the user cache
  (``<cache>/refs/<scene name>/``) and reads them first, then the committed ones.
- Any other scene (a user's own file) is written to and read from the user cache only:
  ``<cache>/refs/<scene name>-<hash>/``, ``<hash>`` the first 8 hexadecimal digits of the SHA-256
  of the scene file's absolute path, so that two scenes of the same name in two folders never share
  a reference (a scene built in memory, without a file, is keyed by its name alone).

``<cache>`` is :func:`lightlab.mitsuba_bridge.variants.cache_dir`: ``$LIGHTLAB_CACHE_DIR``, else
``$XDG_CACHE_HOME/lightlab``, else ``~/.cache/lightlab``. The user cache, not a folder beside the
scene (``<scene folder>/.lightlab-refs/``), is the default for a user's scene: the scene's folder may
be read-only, shared or under the user's version control (a reference beside it would dirty that
working tree), while the cache is this user's own, always writable and disposable. Nothing is ever
written into the installed package, and no user scene's reference into the checkout's
``reference_scenes/``: a fresh clone's ``make report`` leaves ``git status`` clean.

Every file carries the provenance: scene content hash, bridge version, Mitsuba and Dr.Jit versions,
variant, spp, seeds and wall time. A reference is *stale* when the scene file (or a mesh it uses),
the translation (:data:`~lightlab.mitsuba_bridge.translate.BRIDGE_VERSION`) or the Mitsuba/Dr.Jit
version changed, or when fewer samples than asked for were used; stale references are regenerated.
A reference that cannot be read is an error naming the file (regenerate it with
``lightlab reference SCENE``).

The sample budget is chosen to reach a requested standard error (:data:`RELATIVE_ERROR` of the
pixel value, 95th percentile of lit pixels, from a 256-spp pilot), not hard-coded.

On a worker of a distributed run (:mod:`lightlab.execution`) no reference is written where it
belongs: inside :func:`deferred_writes` new references are collected as plain data, which the unit
returns, and the client writes them into its own cache (:func:`write_references`), so no shared
filesystem is assumed and an interrupted run leaves the cache as it was.

- :func:`refs_dir`, :func:`scene_refs_dir`, :func:`is_shipped`, :func:`provenance`,
  :class:`Reference`, :func:`load_reference`, :func:`make_reference`, :func:`ensure_reference`,
  :func:`load_probe_reference`, :func:`ensure_probe_reference`, :func:`deferred_writes`,
  :func:`write_references`.
"""

from __future__ import annotations

import hashlib
import json
import os
import time
from collections.abc import Iterator
from contextlib import contextmanager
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

__all__ = ["refs_dir", "scene_refs_dir", "is_shipped", "SHIPPED_REFS_DIR", "provenance", "Reference", "load_reference",
           "make_reference", "ensure_reference", "load_probe_reference", "ensure_probe_reference", "RELATIVE_ERROR",
           "MAX_SPP", "deferred_writes", "write_references"]

_DEFERRED: list[list[dict]] = []
"""The collections of :func:`deferred_writes` now open (the innermost last)."""


@contextmanager
def deferred_writes() -> Iterator[list[dict]]:
    """Collect the references rendered inside the block instead of writing them: yields the list
    that receives, per new reference, ``{"kind": "image", "camera", "mean", "xyz", "var", "meta"}``
    (arrays in W/(m^2 sr)) or ``{"kind": "probes", "probes", "meta"}``; give it to
    :func:`write_references` where the cache lives."""
    pending: list[dict] = []
    _DEFERRED.append(pending)
    try:
        yield pending
    finally:
        _DEFERRED.remove(pending)


def write_references(scene: Scene, pending: list[dict], root: str | Path | None = None) -> list[Path]:
    """Write references collected by :func:`deferred_writes` for ``scene`` into its folder
    (:func:`scene_refs_dir` here: the client's cache, whatever the worker's was); returns the files."""
    out = []
    for item in pending:
        if item["kind"] == "image":
            out.append(_write_image(scene, item["camera"], item["mean"], item["xyz"], item["var"], item["meta"], root))
        else:
            out.append(_write_probes(scene, item["probes"], item["meta"], root))
    return out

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


def is_shipped(scene: Scene) -> bool:
    """Whether ``scene`` is a shipped reference scene: its file lies in :data:`REFERENCE_SCENES_DIR`.

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> is_shipped(load_scene("inverse_square")), is_shipped(Scene("in_memory"))
    (True, False)
    """
    return scene.path is not None and Path(scene.path).resolve().parent == Path(REFERENCE_SCENES_DIR).resolve()


def _chosen(override: str | Path | None) -> Path | None:
    """The folder chosen with ``--refs`` (``override``) or ``$LIGHTLAB_REFS_DIR``, else None."""
    if override:
        return Path(override)
    if os.environ.get("LIGHTLAB_REFS_DIR"):
        return Path(os.environ["LIGHTLAB_REFS_DIR"])
    return None


def refs_dir(override: str | Path | None = None, scene: Scene | None = None) -> Path:
    """The root folder the references of ``scene`` are written to, and read from first.

    1. ``override`` (``--refs DIR``), else ``$LIGHTLAB_REFS_DIR``: the one folder references of every
       scene are read from and written to.
    2. Else, for a scene that is not shipped (:func:`is_shipped`; a user's own file), the user cache
       ``cache_dir()/refs`` (``$LIGHTLAB_CACHE_DIR/refs``, else ``$XDG_CACHE_HOME/lightlab/refs``,
       else ``~/.cache/lightlab/refs``), whether lightlab runs from a checkout or is installed.
    3. Else (a shipped scene, or ``scene`` None), when lightlab runs from a checkout (an editable
       install: the shipped folder is writable and not inside a site-packages or dist-packages
       folder), the committed references themselves, :data:`SHIPPED_REFS_DIR`
       (``reference_scenes/refs``): a stale one is re-rendered in place and
       ``lightlab reference --all`` regenerates them there, for a commit.
    4. Else (an installed wheel) the user cache, as in 2: never site-packages.

    In cases 3 and 4 a reference is read from the first of this folder and :data:`SHIPPED_REFS_DIR`
    that holds a fresh one (:func:`_read_dirs`), so a shipped scene's committed reference is read from
    the installed package while it is fresh, and a re-rendered one in the cache wins from then on.
    The folder of one scene inside the root: :func:`scene_refs_dir`.

    Examples
    --------
    >>> refs_dir("elsewhere")
    PosixPath('elsewhere')
    """
    chosen = _chosen(override)
    if chosen is not None:
        return chosen
    if scene is not None and not is_shipped(scene):
        return cache_dir() / "refs"
    if _shipped_is_writable():
        return SHIPPED_REFS_DIR
    return cache_dir() / "refs"


def _key(scene: Scene, override: str | Path | None) -> str:
    """The name of ``scene``'s folder inside its root: the scene's name, and for a user's scene in
    the user cache also a short hash of its file's absolute path (two scenes of one name in two
    folders do not collide)."""
    if _chosen(override) is not None or is_shipped(scene) or scene.path is None:
        return scene.name
    where = hashlib.sha256(str(Path(scene.path).resolve()).encode("utf-8")).hexdigest()[:8]
    return f"{scene.name}-{where}"


def scene_refs_dir(scene: Scene, override: str | Path | None = None) -> Path:
    """The folder the references of ``scene`` are written to: ``refs_dir(override, scene)/<key>``,
    ``<key>`` the scene's name, or for a user's scene in the user cache ``<name>-<8 hex digits of
    the SHA-256 of the scene file's absolute path>`` (the rule: the module's docstring).

    Examples
    --------
    >>> scene_refs_dir(Scene("mine"), "elsewhere")
    PosixPath('elsewhere/mine')
    """
    return refs_dir(override, scene) / _key(scene, override)


def _read_dirs(scene: Scene, root: str | Path | None) -> list[Path]:
    """The folders of ``scene``'s references, in the order they are read (the first fresh one
    wins): :func:`scene_refs_dir`, then, for a shipped scene whose references are written elsewhere
    (an installed package) and no folder chosen (``--refs``, ``$LIGHTLAB_REFS_DIR``), its
    committed ones."""
    write = scene_refs_dir(scene, root)
    committed = SHIPPED_REFS_DIR / scene.name
    if _chosen(root) is not None or not is_shipped(scene) or os.path.abspath(write) == os.path.abspath(committed):
        return [write]
    return [write, committed]


def _regenerate(scene: Scene) -> str:
    """The command that regenerates ``scene``'s references (a user's scene by its file)."""
    return f"lightlab reference {scene.name if is_shipped(scene) or scene.path is None else scene.path}"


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


def _files(folder: Path, camera: Camera | str) -> dict[str, Path]:
    name = camera if isinstance(camera, str) else camera.name
    stem = name.replace("/", "_").replace(" ", "_")
    return {k: folder / f"{stem}.{k}.exr" for k in ("mean", "xyz", "var")}


def load_reference(scene: Scene, camera: Camera, root: Path | None = None) -> tuple[MitsubaImage, dict] | None:
    """The cached reference of ``camera``, or None when there is none: the first fresh one of the
    folders of :func:`_read_dirs`, else the first one found (stale: the caller judges).

    Raises
    ------
    LightlabError
        A reference file exists but cannot be read (corrupted, truncated, wrong size).
    """
    dirs = _read_dirs(scene, root)
    if len(dirs) == 1:
        return _load_from(scene, camera, dirs[0])
    found, _ = _lookup(scene, camera, root, None)
    if found is not None:
        return found[0], found[1]
    for folder in dirs:
        try:
            loaded = _load_from(scene, camera, folder)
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
    for folder in _read_dirs(scene, root):
        try:
            loaded = _load_from(scene, camera, folder)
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
    """The reference of ``camera`` in ``folder`` (one of :func:`_read_dirs`), or None."""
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
                                f"{camera.width}x{camera.height}; regenerate it with '{_regenerate(scene)}'")
        if not np.all(np.isfinite(rgb)):
            raise LightlabError(f"{path}: reference holds NaN or Inf; regenerate it with '{_regenerate(scene)}'")
        arrays[key] = rgb.astype(np.float64)
        meta = m if key == "mean" else meta
    try:
        image = MitsubaImage(camera.name, arrays["mean"], arrays["xyz"], arrays["var"], int(meta["spp"]),
                             int(meta.get("pass_spp", 0)), tuple(json.loads(str(meta.get("seeds", "[]")))),
                             float(meta.get("seconds", 0.0)), float(meta.get("first_pass_seconds", 0.0)),
                             str(meta.get("variant", "")), int(meta.get("threads", 0)))
    except (KeyError, ValueError, TypeError) as exc:
        raise LightlabError(f"{files['mean']}: reference metadata is incomplete ({exc}); regenerate it with "
                            f"'{_regenerate(scene)}'") from None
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
    if _DEFERRED:
        _DEFERRED[-1].append({"kind": "image", "camera": camera.name, "mean": image.mean, "xyz": image.mean_xyz,
                              "var": image.var_xyz, "meta": meta})
        return Reference(image, meta, _files(scene_refs_dir(scene, root), camera)["mean"], f"rendered ({why})")
    return Reference(image, meta, _write_image(scene, camera.name, image.mean, image.mean_xyz, image.var_xyz, meta, root),
                     f"rendered ({why})")


def _write_image(scene: Scene, camera: str, mean: np.ndarray, xyz: np.ndarray, var: np.ndarray, meta: dict,
                 root: str | Path | None) -> Path:
    """Write one camera's reference (three EXRs, the mean last: its presence completes the set)."""
    folder = scene_refs_dir(scene, root)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LightlabError(f"{folder}: cannot create the reference folder: {exc.strerror}") from None
    files = _files(folder, camera)
    write_exr(files["xyz"], xyz, meta | {"content": "mean XYZ"})
    write_exr(files["var"], var, meta | {"content": "per-sample variance XYZ"})
    write_exr(files["mean"], mean, meta | {"content": "mean RGB"})
    return files["mean"]


def ensure_reference(scene: Scene, camera: Camera, spp: int | None = None, refresh: bool = False,
                     root: Path | None = None, variant: str | None = None) -> Reference:
    """A fresh reference: a cached one whose provenance matches (the first of :func:`_read_dirs`),
    else a new one, written to :func:`scene_refs_dir`."""
    if not refresh:
        found, stale = _lookup(scene, camera, root, spp)
        if found is not None:
            image, meta, folder = found
            return Reference(image, meta, _files(folder, camera)["mean"], "cached")
        if stale is not None:
            reason, meta = stale
            budget = spp or (int(meta.get("spp", 0)) if meta else 0) or None
            ref = make_reference(scene, camera, budget, root, variant)
            return Reference(ref.image, ref.metadata, ref.path, f"rendered (stale: {reason})")
    return make_reference(scene, camera, spp, root, variant)


def _probe_path(scene: Scene, root: Path | None) -> Path:
    """Where a new probe reference is written."""
    return scene_refs_dir(scene, root) / "probes.json"


def load_probe_reference(scene: Scene, root: Path | None = None, spp: int | None = None
                         ) -> tuple[list[dict], dict] | None:
    """Cached Mitsuba probe values and provenance, or None: the first fresh one of the folders of
    :func:`_read_dirs`, else the first one found (stale: the caller judges)."""
    first = None
    dirs = _read_dirs(scene, root)
    want = provenance(scene) if len(dirs) > 1 else None
    for folder in dirs:
        loaded = _load_probes_from(scene, folder / "probes.json")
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
                            f"'{_regenerate(scene)}'") from None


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
    if _DEFERRED:
        _DEFERRED[-1].append({"kind": "probes", "probes": probes, "meta": meta})
    else:
        _write_probes(scene, probes, meta, root)
    return probes, meta, status


def _write_probes(scene: Scene, probes: list[dict], meta: dict, root: str | Path | None) -> Path:
    path = _probe_path(scene, root)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise LightlabError(f"{path.parent}: cannot create the reference folder: {exc.strerror}") from None
    write_text_atomically(path, json.dumps({"provenance": meta, "probes": probes}, indent=1))
    return path

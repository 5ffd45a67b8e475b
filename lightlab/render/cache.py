"""
lightlab's renders, cached within a run
=======================================

A report renders the same scene's camera in several units of work: the scene's own checks, its
sensitivity row and the planted faults that transform lightlab's image or the reference (not
those that hand the renderer another scene). Within one run those units share one render through
a folder of ``.npy`` files named by the render's content key (:func:`render_key`): the scene's
content hash (its file and everything it loads), the camera and whether the scene was made
comparable with Mitsuba. ``lightlab report`` opens a folder for the run (:func:`run_cache`, in the
environment variable :data:`ENV`, so local worker processes inherit it) and removes it when the
run ends; without it nothing is cached. A cache that cannot be read or written (a remote Dask
worker without the folder, a full disk) is a miss, never an error: the render is made instead.

- :func:`render_key`, :func:`cached_image`, :func:`store_image`, :func:`run_cache`, :data:`ENV`.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from lightlab import __version__
from lightlab.scene.schema import Camera, Scene

__all__ = ["ENV", "render_key", "cached_image", "store_image", "run_cache"]

ENV = "LIGHTLAB_RENDER_CACHE"
"""The folder of the run's cached renders (set by :func:`run_cache`; unset: no caching)."""


def render_key(scene: Scene, camera: Camera, comparable: bool) -> str | None:
    """The content key of lightlab's default render of ``camera`` in ``scene`` (None: a scene
    without a content hash, built in code, is never cached).

    Examples
    --------
    >>> from lightlab.scene import load_scene
    >>> s = load_scene("lambert_sphere")
    >>> k = render_key(s, s.cameras[0], False)
    >>> len(k), k == render_key(s, s.cameras[0], True)
    (64, False)
    """
    if not scene.content_hash:
        return None
    c = camera
    fields = (scene.content_hash, bool(comparable), c.name, tuple(c.origin), tuple(c.target), tuple(c.up),
              c.fov, c.width, c.height, c.spp, __version__)
    return hashlib.sha256(repr(fields).encode()).hexdigest()


def _folder() -> Path | None:
    folder = os.environ.get(ENV)
    return Path(folder) if folder else None


def cached_image(key: str | None) -> np.ndarray | None:
    """The cached (H, W, 3) image of ``key``, or None (no run cache, not cached, unreadable)."""
    folder = _folder()
    if key is None or folder is None:
        return None
    try:
        return np.load(folder / f"{key}.npy", allow_pickle=False)
    except (OSError, ValueError):
        return None


def store_image(key: str | None, image: np.ndarray) -> None:
    """Cache ``image`` under ``key`` (atomically: written beside, then renamed); quietly nothing
    without a run cache or when the folder cannot be written."""
    folder = _folder()
    if key is None or folder is None:
        return
    try:
        with tempfile.NamedTemporaryFile(dir=folder, suffix=".tmp", delete=False) as f:
            np.save(f, np.ascontiguousarray(image), allow_pickle=False)
        os.replace(f.name, folder / f"{key}.npy")
    except OSError:
        try:
            os.unlink(f.name)
        except (OSError, UnboundLocalError):
            pass


@contextmanager
def run_cache() -> Iterator[Path | None]:
    """A folder of cached renders for the duration of a run, in :data:`ENV` (an existing setting is
    kept as it is, and not removed); the folder is removed and the variable restored on exit.

    Examples
    --------
    >>> with run_cache() as folder:
    ...     os.environ[ENV] == str(folder), folder.is_dir()
    (True, True)
    >>> folder.exists()
    False
    """
    if os.environ.get(ENV):
        yield Path(os.environ[ENV])
        return
    folder = Path(tempfile.mkdtemp(prefix="lightlab-renders-"))
    os.environ[ENV] = str(folder)
    try:
        yield folder
    finally:
        os.environ.pop(ENV, None)
        shutil.rmtree(folder, ignore_errors=True)

"""
Publishing a report folder
==========================

``lightlab report`` never leaves a half-written report: the new report is built in a temporary
folder beside its destination (``.NAME.XXXXXXXX.tmp``), the previous report is moved aside
(``reports/latest`` -> ``reports/previous``, any other ``X`` -> ``X.previous``, replacing an older
one) and the new folder is renamed into place. Anything that fails on the way (an error, Ctrl-C)
removes the temporary folder and leaves the previous report as it was.

- :func:`check_destination`  the checks on a destination: a folder name, not a file, not a
  foreign folder (one with files but no results.json).
- :func:`publish`            build into a temporary folder, then rename it into place.
- :func:`write_report`       what a report folder holds: results.json, index.html and the
  artefacts it references (copied from an earlier report for ``--from``).

The published folders and files have ordinary permissions (``0777`` / ``0666`` less the umask:
0755 / 0644 with the usual 022), not the 0700 of a temporary folder.

Errors are :class:`lightlab.errors.LightlabError`, one line that names the destination as the user
gave it (``option shown``: the CLI's ``--out reports/latest``).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from lightlab import interrupt
from lightlab.errors import LightlabError
from lightlab.report.page import build_page
from lightlab.results import write_results

__all__ = ["check_destination", "publish", "write_report", "previous_path"]

T = TypeVar("T")


def previous_path(out: Path) -> Path:
    """Where the report at ``out`` is kept when a new one replaces it: ``previous`` beside
    ``latest``, ``X.previous`` beside any other ``X``."""
    return out.with_name("previous") if out.name == "latest" else out.with_name(out.name + ".previous")


def check_destination(out: Path, *, shown: str | None = None, option: str = "--out",
                      create_parent: bool = False) -> None:
    """Refuse a destination that cannot take a report, before anything is measured or written.

    Parameters
    ----------
    out
        The report folder to create or replace (resolved: an absolute path).
    shown, option
        How messages name it: ``f"{option} {shown}"`` (``shown`` defaults to ``out``).
    create_parent
        True when a missing parent folder will be created (:func:`publish`): it only has to be
        possible (no file in the way); False: the parent must exist.

    Raises
    ------
    LightlabError
        ``out`` names no folder (``/``), its parent does not exist (or, with ``create_parent``,
        lies below a file), ``out`` is a file, or a non-empty folder without results.json.
    """
    what = f"{option} {out if shown is None else shown}"
    parent = out.parent
    if out == parent or not out.name:
        raise LightlabError(f"{what}: name a report folder to create or replace (e.g. reports/latest)")
    if not parent.is_dir():
        if not create_parent:
            raise LightlabError(f"{what}: folder {parent} does not exist")
        existing = parent
        while not existing.exists() and existing != existing.parent:
            existing = existing.parent
        if not existing.is_dir():
            raise LightlabError(f"{what}: {existing} is not a folder")
    if out.exists() and not out.is_dir():
        raise LightlabError(f"{what}: exists and is not a folder")
    if out.is_dir() and any(out.iterdir()) and not (out / "results.json").exists():
        raise LightlabError(f"{what}: an existing folder that is not a lightlab report (no results.json); "
                            "choose another")


def publish(build: Callable[[Path], T], out: Path, *, shown: str | None = None, option: str = "--out",
            create_parent: bool = False) -> T:
    """Build a report in a temporary folder beside ``out`` and rename it into place.

    Parameters
    ----------
    build
        ``build(folder)`` writes the report into ``folder`` (an empty folder on the same file
        system as ``out``; see :func:`write_report`) and returns what :func:`publish` returns.
    out
        The report folder to create or replace; an existing report there moves to
        :func:`previous_path` (an older previous report is removed).
    shown, option, create_parent
        As for :func:`check_destination`, which runs first; with ``create_parent`` the missing
        folders above ``out`` are created (0777 less the umask) and removed again when the
        publication fails.

    Returns
    -------
    What ``build`` returned.

    Raises
    ------
    LightlabError
        A destination :func:`check_destination` refuses, or no folder can be made beside it;
        whatever ``build`` raises (``KeyboardInterrupt`` included) passes through, after the
        temporary folder is removed and the previous report is left untouched.
    """
    out = Path(out)
    check_destination(out, shown=shown, option=option, create_parent=create_parent)
    parent = out.parent
    created = _make_parents(parent, f"{option} {out if shown is None else shown}") if create_parent else []
    try:
        work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".tmp", dir=parent))
    except OSError as exc:
        _remove_empty(created)
        raise LightlabError(f"{option} {out}: cannot write in {parent}: {exc.strerror}") from None
    try:
        result = build(work)
        interrupt.check()  # an interrupt that some measurement swallowed: publish nothing
        _ordinary_permissions(work)
        if out.exists():
            previous = previous_path(out)
            if previous.exists():
                shutil.rmtree(previous)
            out.rename(previous)
        work.rename(out)
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        _remove_empty(created)
        raise
    return result


def write_report(doc: dict, folder: Path, artefacts_from: Path | None = None) -> Path:
    """Write a report into ``folder``: results.json (checked against the schema) and index.html.

    ``artefacts_from``: the folder of an earlier results.json (``--from``), whose ``artefacts/``
    (the EXRs and previews the document references) are copied along when it has one; a measured
    run has written its artefacts into ``folder`` already. Returns the page's path.
    """
    if artefacts_from is not None and (artefacts_from / "artefacts").is_dir():
        shutil.copytree(artefacts_from / "artefacts", folder / "artefacts")
    write_results(folder / "results.json", doc)
    return build_page(doc, folder)


def _make_parents(folder: Path, what: str) -> list[Path]:
    """Create ``folder`` and its missing parents; return those created, innermost first."""
    missing = []
    f = folder
    while not f.exists() and f != f.parent:
        missing.append(f)
        f = f.parent
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _remove_empty([m for m in missing if m.is_dir()])
        raise LightlabError(f"{what}: cannot create folder {folder}: {exc.strerror}") from None
    return missing


def _remove_empty(folders: list[Path]) -> None:
    for f in folders:  # innermost first
        try:
            f.rmdir()
        except OSError:
            return


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _ordinary_permissions(root: Path) -> None:
    """Folders 0777 and files 0666 (0777 where executable), less the umask: the temporary folder
    (and any file written through one) starts as 0700 / 0600."""
    mask = _umask()
    os.chmod(root, 0o777 & ~mask)
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames:
            path = os.path.join(dirpath, name)
            if not os.path.islink(path):
                os.chmod(path, 0o777 & ~mask)
        for name in filenames:
            path = os.path.join(dirpath, name)
            if os.path.islink(path):
                continue
            executable = os.stat(path).st_mode & 0o111
            os.chmod(path, (0o777 if executable else 0o666) & ~mask)

"""
Image files
===========

Reading and writing the images lightlab produces, one file format per module:

- :mod:`lightlab.io.exr`  linear float32 RGB OpenEXR images with string/number metadata (the only
  importer of OpenEXR, imported lazily)
- :mod:`lightlab.io.png`  8-bit sRGB PNG previews for eyes (the only importer of Pillow)

Both write atomically through :func:`replace_atomically`: the data goes to a temporary file in the
destination folder, which then replaces the destination in one ``os.replace``, so a failed write
never leaves a half-written file or destroys the previous one.

- :func:`replace_atomically`

May import: :mod:`lightlab.physics` (the sRGB transfer curve of previews), :mod:`lightlab.errors`.

References
----------
- POSIX ``rename(2)``: the replacement of the destination is atomic within one file system.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable

__all__ = ["replace_atomically", "write_text_atomically"]


def replace_atomically(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Create or replace ``path`` with what ``write`` writes to a temporary file beside it.

    Parameters
    ----------
    path
        Destination file; its folder must exist.
    write
        Called once with the path (a ``str``) of an empty temporary file in the destination folder;
        it writes the complete new content there. If it raises, the temporary file is removed, the
        destination is left as it was, and the exception propagates.

    Returns
    -------
    Path
        The destination path.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> tmp = tempfile.TemporaryDirectory()
    >>> folder = pathlib.Path(tmp.name)
    >>> out = replace_atomically(folder / "a.txt", lambda part: pathlib.Path(part).write_text("hi"))
    >>> out.read_text(), sorted(p.name for p in folder.iterdir())
    ('hi', ['a.txt'])
    >>> tmp.cleanup()
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    try:
        write(tmp)
        # mkstemp creates the file with mode 0600; give it the usual permissions for a new file.
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path


def write_text_atomically(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Create or replace a text file atomically (:func:`replace_atomically`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     write_text_atomically(pathlib.Path(d) / "a.txt", "hi").read_text()
    'hi'
    """
    return replace_atomically(path, lambda tmp: Path(tmp).write_text(text, encoding=encoding))

"""Atomic file writes: a reader sees the old file or the new one, never half of one.

Every writer of a finished file in the package (run logs, Jacobian tables, gain files,
report pages, campaign records) goes through :func:`atomic_writer`: the data is written
to a temporary file in the destination's folder (so the final rename stays on one file
system), flushed and fsynced, then moved onto the destination with :func:`os.replace`.
On any error, Ctrl-C included, the temporary file is removed and an existing
destination is left as it was.

The folder itself is not fsynced after the rename: after a power cut the folder may
still show the old file, but never a partial new one.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from pathlib import Path
from typing import IO, Iterator

__all__ = ["atomic_writer", "atomic_write_bytes", "atomic_write_text", "temporary_path_for"]

_TEMP_SUFFIX = ".tmp"


def temporary_path_for(path: str | os.PathLike) -> Path:
    """A fresh temporary-file name beside ``path``: ``.<name>.<12 hex digits>.tmp``.

    Parameters
    ----------
    path : str or os.PathLike
        The destination file.

    Returns
    -------
    pathlib.Path
        A name in the destination's folder, hidden (leading dot) and random, so
        concurrent writers of the same destination never share a temporary file.
    """
    path = Path(path)
    return path.with_name(f".{path.name}.{secrets.token_hex(6)}{_TEMP_SUFFIX}")


@contextlib.contextmanager
def atomic_writer(path: str | os.PathLike, mode: str = "wb", *,
                  encoding: str | None = None, newline: str | None = None
                  ) -> Iterator[IO]:
    """Open a temporary file for writing that replaces ``path`` when the block ends.

    Parameters
    ----------
    path : str or os.PathLike
        The destination file.  Its folder must exist.
    mode : {"wb", "w"}, optional
        Binary (default) or text.
    encoding : str, optional
        Text mode only; default ``"utf-8"``.
    newline : str, optional
        Text mode only, as for :func:`open`.

    Yields
    ------
    file object
        The open temporary file; its ``name`` is the temporary path, so the block may
        re-read or check what it wrote (after ``flush()``) before it is committed.

    Notes
    -----
    When the block ends normally the file is flushed, fsynced, closed and moved onto
    ``path`` with :func:`os.replace`.  When it raises (any ``BaseException``), the
    temporary file is removed, ``path`` is untouched and the exception propagates.
    The new file gets the permissions of a newly created file (``0o666`` less the
    umask), as with :func:`open`; :mod:`tempfile`'s files would be ``0o600``, which is
    why the temporary file is created here with ``open(..., "x")``.
    """
    if mode not in ("wb", "w"):
        raise ValueError(f"mode must be 'wb' or 'w', got {mode!r}")
    if mode == "wb" and (encoding is not None or newline is not None):
        raise ValueError("encoding and newline are for text mode")
    final = Path(path)
    while True:  # a clash of 48 random bits is all but impossible; retry if it happens
        temp = temporary_path_for(final)
        try:
            if mode == "wb":
                stream = open(temp, "xb")
            else:
                stream = open(temp, "x", encoding=encoding or "utf-8", newline=newline)
            break
        except FileExistsError:
            continue
    try:
        with stream:
            yield stream
            stream.flush()
            os.fsync(stream.fileno())
        os.replace(temp, final)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(temp)
        raise


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (see :func:`atomic_writer`).

    Parameters
    ----------
    path : str or os.PathLike
        The destination file; its folder must exist.
    data : bytes-like
        The whole new content.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    with atomic_writer(path, "wb") as stream:
        stream.write(data)
    return Path(path)


def atomic_write_text(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically (see :func:`atomic_writer`).

    Parameters
    ----------
    path : str or os.PathLike
        The destination file; its folder must exist.
    text : str
        The whole new content (newlines written as given).
    encoding : str, optional
        Default ``"utf-8"``.

    Returns
    -------
    pathlib.Path
        ``path``.
    """
    with atomic_writer(path, "w", encoding=encoding, newline="") as stream:
        stream.write(text)
    return Path(path)

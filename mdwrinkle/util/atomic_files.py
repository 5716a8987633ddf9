"""Whole files written atomically: a temporary file beside the file, then a rename.

A reader (or a rerun after a kill) sees the old file or the new one, never a
part; the temporary file is removed when the writing fails; an I/O error
(disk full, file-size limit, permission) is an ``OSError`` that names the
file, not the temporary one.  Nothing is written through a link: the
temporary file is created afresh in the file's own folder (``O_EXCL |
O_NOFOLLOW``, an unguessable name, so nothing can be planted there), and a
symbolic link where the file should be is refused in one line
(:func:`mdwrinkle.util.no_follow.refuse_link`) rather than replaced or
followed.  Light on imports (the sweep and the command line use it).
"""

from __future__ import annotations

import contextlib
import json
import os
import secrets
from pathlib import Path
from typing import Any, Iterator

from mdwrinkle.util.no_follow import NOFOLLOW, refuse_link


def naming(exc: OSError, path: Path) -> OSError:
    """``exc`` as an OSError of the same kind whose file is ``path`` (an error raised by
    a write often names no file, or a temporary one)."""
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def temporary_pattern(name: str) -> str:
    """The glob of the temporary files :func:`atomic_path` makes for the file ``name``
    (what a killed writer leaves behind)."""
    return f".{name}.*.tmp*"


def temporary_file(path: Path) -> Path:
    """A new, empty temporary file beside ``path`` for :func:`atomic_path`: hidden,
    of an unguessable name, created exclusively (never an existing file or a link),
    and ending in ``path``'s suffix (the writers of NumPy and Matplotlib choose the
    format by it)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | NOFOLLOW | getattr(os, "O_CLOEXEC", 0)
    while True:
        tmp = path.with_name(f".{path.name}.{os.getpid()}-{secrets.token_hex(6)}.tmp{path.suffix}")
        try:
            os.close(os.open(tmp, flags, 0o666))
            return tmp
        except FileExistsError:  # pragma: no cover - 48 random bits taken
            continue


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Write ``path`` atomically: the block writes the path it is given (a
    :func:`temporary_file` beside ``path``), which is renamed to ``path`` when
    the block ends and removed if it fails.

    Raises
    ------
    ParameterError
        ``path`` is a symbolic link (refused before anything is written).
    OSError
        An I/O error of the block or of the rename, naming ``path``.
    """
    path = Path(path)
    refuse_link(path)
    try:
        tmp = temporary_file(path)
    except OSError as exc:
        raise naming(exc, path) from None
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException as exc:
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(exc, OSError):
            raise naming(exc, path) from None
        raise


def write_json(path: Path, data: Any) -> None:
    """Write JSON atomically."""
    text = json.dumps(data, indent=2, sort_keys=False) + "\n"
    with atomic_path(path) as tmp:
        tmp.write_text(text)

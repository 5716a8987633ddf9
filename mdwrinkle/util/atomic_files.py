"""Whole files written atomically: a temporary name beside the file, then a rename.

A reader (or a rerun after a kill) sees the old file or the new one, never a
part; the temporary file is removed when the writing fails; an I/O error
(disk full, file-size limit, permission) is an ``OSError`` that names the
file, not the temporary one.  Light on imports (the sweep and the command
line use it).
"""

from __future__ import annotations

import contextlib
import json
import os
from pathlib import Path
from typing import Any, Iterator


def naming(exc: OSError, path: Path) -> OSError:
    """``exc`` as an OSError of the same kind whose file is ``path`` (an error raised by
    a write often names no file, or a temporary one)."""
    return OSError(exc.errno, exc.strerror or str(exc), str(path))


def temporary_name(path: Path) -> Path:
    """The temporary name beside ``path`` that :func:`atomic_path` writes to: hidden,
    this process's, and ending in ``path``'s suffix (the writers of NumPy and
    Matplotlib choose the format by it)."""
    return path.with_name(f".{path.name}.{os.getpid()}.tmp{path.suffix}")


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Write ``path`` atomically: the block writes the path it is given (a
    :func:`temporary_name` beside ``path``), which is renamed to ``path`` when
    the block ends and removed if it fails.

    Raises
    ------
    OSError
        An I/O error of the block or of the rename, naming ``path``.
    """
    path = Path(path)
    tmp = temporary_name(path)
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



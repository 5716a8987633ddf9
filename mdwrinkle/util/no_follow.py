"""A run folder's members are never followed as links.

A link planted where a run's file should be (``ln -s ~/victim.txt F/run.lock``)
must not make a command write, truncate or read another file.  So a member is
opened with ``O_NOFOLLOW`` and checked to be a plain file (:func:`open_member`;
one written in place, such as a lock, also a file of one name, not a hard link
to another), and a path about to be replaced by an atomic rename is checked with
``lstat`` (:func:`refuse_link`).  A refusal is one line
(:class:`~mdwrinkle.errors.ParameterError`, exit 2) naming the member; nothing is
written, removed or read through it.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

from mdwrinkle.errors import ParameterError

#: ``os.O_NOFOLLOW`` where the system has it (POSIX); elsewhere :func:`open_member`
#: checks with ``lstat`` first.
NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)

#: The advice closing every refusal of a link.
REMOVE_IT = "a run folder's files are never followed as links: remove it, or use another folder"


def link_refused(path: str | Path) -> ParameterError:
    """The one-line refusal of a symbolic link at ``path``."""
    return ParameterError(f"{path}: is a symbolic link; {REMOVE_IT}")


def refuse_link(path: str | Path) -> None:
    """Raise :func:`link_refused` if ``path`` is a symbolic link (dangling or not);
    nothing if it is missing or anything else."""
    try:
        mode = os.lstat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        return
    if stat.S_ISLNK(mode):
        raise link_refused(path)


def open_member(path: str | Path, flags: int, own: bool = False, mode: int = 0o666) -> int:
    """A descriptor of the plain file ``path``, opened with ``flags | O_NOFOLLOW``.

    Parameters
    ----------
    path : path
    flags : int
        ``os.O_RDONLY``, ``os.O_RDWR | os.O_CREAT``, ...
    own : bool
        The file will be written in place (a lock, an appended CSV): it must also
        have one name only (a hard link to another file is refused).
    mode : int
        Permissions of a file created (less the umask).

    Raises
    ------
    ParameterError
        ``path`` is a symbolic link, not a plain file, or (``own``) a hard link.
    OSError
        Any other failure to open it (missing, permission).
    """
    if not NOFOLLOW:  # pragma: no cover - not POSIX
        refuse_link(path)
    try:
        fd = os.open(path, flags | NOFOLLOW | getattr(os, "O_CLOEXEC", 0), mode)
    except OSError as exc:
        if exc.errno == errno.ELOOP or (exc.errno == errno.EEXIST and os.path.islink(path)):
            raise link_refused(path) from None
        raise
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise ParameterError(f"{path}: not a plain file; {REMOVE_IT}")
        if own and info.st_nlink > 1:
            raise ParameterError(f"{path}: a hard link ({info.st_nlink} names of one file), "
                                 f"which this command would write into; {REMOVE_IT}")
    except BaseException:
        os.close(fd)
        raise
    return fd


def read_member(path: str | Path, limit: int) -> bytes:
    """The bytes of the plain file ``path`` (never through a link), at most ``limit``.

    Raises
    ------
    ParameterError
        A link, not a plain file, or larger than ``limit`` bytes.
    OSError
        It cannot be read (missing, permission).
    """
    fd = open_member(path, os.O_RDONLY)
    with os.fdopen(fd, "rb") as handle:
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise ParameterError(f"{path}: larger than {limit} bytes; not a file of mdwrinkle")
    return data

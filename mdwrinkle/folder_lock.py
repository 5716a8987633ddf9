"""One writer per folder: an exclusive ``fcntl.flock`` on a lock file inside it.

Used by ``mdwrinkle run`` and ``mdwrinkle plot`` (``<run>/run.lock``,
:data:`RUN_LOCK`) and by the sweep for each of its points
(``sweep_point.lock``).  The kernel releases the lock when its holder exits
or is killed, however it dies, so a dead writer never blocks a folder; the
file names the holder (PID, host, since when) for the refusal's message,
and is removed when the holder is done.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import time
from pathlib import Path
from typing import Iterator

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: folders are not locked
    fcntl = None

from mdwrinkle.errors import FolderLocked

#: Lock file of a run folder (``mdwrinkle run``, ``mdwrinkle plot``).
RUN_LOCK = "run.lock"


def lock_holder(folder: str | Path, name: str) -> dict:
    """What the lock file ``folder/name`` says about its holder (``pid``, ``host``,
    ``since``), or {} (no holder, or an unreadable file)."""
    try:
        return json.loads((Path(folder) / name).read_text() or "{}")
    except (OSError, ValueError):
        return {}


@contextlib.contextmanager
def folder_lock(folder: str | Path, name: str = RUN_LOCK,
                advice: str = "wait until it has ended") -> Iterator[Path]:
    """Hold the exclusive lock ``folder/name`` while the block runs.

    The file is locked with ``fcntl.flock`` and holds ``{"pid", "host",
    "since"}`` of the holder; it is removed when the block ends, so a finished
    command leaves no lock file (one left by a killed holder is stale, and
    taken over).  A lock taken on a file that its holder removed in the
    meantime is dropped and taken again on the new file, so two processes
    never both hold a folder.  Without ``fcntl`` (not POSIX) nothing is locked.

    Raises
    ------
    FolderLocked
        If another process (or another open of the file in this one) holds
        the lock; the one-line message names the holder's PID and ``advice``.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    if fcntl is None:  # pragma: no cover
        yield path
        return
    fd = _locked_file(path, folder, name, advice)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                 "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}).encode())
        try:
            yield path
        finally:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()  # while still locked: nobody else can be using it
    finally:
        os.close(fd)  # releases the lock


def _locked_file(path: Path, folder: Path, name: str, advice: str) -> int:
    """A descriptor of ``path`` holding its exclusive lock (see :func:`folder_lock`)."""
    while True:
        fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            holder = lock_holder(folder, name)
            who = (f"PID {holder.get('pid')} on {holder.get('host')} since {holder.get('since')}"
                   if holder else "another process")
            raise FolderLocked(f"{folder}: being run by {who} (lock file {path}); {advice}") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.stat(path))
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # its holder removed the file after we opened it: try the new one

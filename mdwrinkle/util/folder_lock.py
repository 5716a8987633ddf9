"""One writer per folder: an exclusive ``fcntl.flock`` on a lock file inside it.

Used by ``mdwrinkle run`` and ``mdwrinkle plot`` (the run folder's lock,
:data:`mdwrinkle.runner.folder.RUN_LOCK`) and by the sweep for each of its points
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

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: folders are not locked
    fcntl = None

from mdwrinkle.errors import FolderLocked

def lock_holder(folder: str | Path, name: str) -> dict:
    """What the lock file ``folder/name`` says about its holder (``pid``, ``host``,
    ``since``), or {} (no holder, or an unreadable file)."""
    try:
        return json.loads((Path(folder) / name).read_text() or "{}")
    except (OSError, ValueError):
        return {}


#: Locks this process holds: absolute lock-file path -> [descriptor, holders].
_HELD: dict[str, list[int]] = {}


class FolderLock:
    """The exclusive lock ``folder/name``: :meth:`acquire`, :meth:`release`, or ``with``.

    The file is locked with ``fcntl.flock`` and holds ``{"pid", "host",
    "since"}`` of the holder; it is removed when the last holder releases
    it, so a finished command leaves no lock file (one left by a killed
    holder is stale, and taken over).  A lock taken on a file that its holder
    removed in the meantime is dropped and taken again on the new file, so
    two processes never both hold a folder.  A ``reentrant`` lock may be
    taken again by the process that holds it (the command line holds a run
    folder's lock around a run that takes it too); otherwise a second taking,
    in this process or another, is refused.  Without ``fcntl`` (not POSIX)
    nothing is locked.

    Raises
    ------
    FolderLocked
        From :meth:`acquire` if another process holds the lock; the one-line
        message names the holder's PID and ``advice``.
    """

    def __init__(self, folder: str | Path, name: str,
                 advice: str = "wait until it has ended", reentrant: bool = False):
        self.folder, self.name, self.advice = Path(folder), name, advice
        self.reentrant = reentrant
        self.path = self.folder / name
        self.held = False

    def acquire(self) -> "FolderLock":
        if self.held:
            return self
        self.folder.mkdir(parents=True, exist_ok=True)
        key = os.path.abspath(self.path)
        if key in _HELD and self.reentrant:
            _HELD[key][1] += 1
        elif fcntl is not None:
            fd = _locked_file(self.path, self.folder, self.name, self.advice)
            try:
                os.ftruncate(fd, 0)
                os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                         "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}).encode())
            except BaseException:
                os.close(fd)
                raise
            _HELD[key] = [fd, 1]
        self.held = True
        return self

    def release(self) -> None:
        if not self.held:
            return
        self.held = False
        key = os.path.abspath(self.path)
        entry = _HELD.get(key)
        if entry is None:  # pragma: no cover - not POSIX
            return
        entry[1] -= 1
        if entry[1] == 0:
            del _HELD[key]
            with contextlib.suppress(FileNotFoundError):
                self.path.unlink()  # while still locked: nobody else can be using it
            os.close(entry[0])  # releases the lock

    def __enter__(self) -> Path:
        self.acquire()
        return self.path

    def __exit__(self, *exc) -> None:
        self.release()


def folder_lock(folder: str | Path, name: str,
                advice: str = "wait until it has ended", reentrant: bool = False) -> FolderLock:
    """The lock ``folder/name`` (:class:`FolderLock`), to hold with ``with``."""
    return FolderLock(folder, name, advice, reentrant)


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

"""One writer per folder: an exclusive ``fcntl.flock`` on a lock file inside it.

Used by ``mdwrinkle run`` and ``mdwrinkle plot`` (the run folder's lock,
:data:`mdwrinkle.runner.folder.RUN_LOCK`) and by the sweep for each of its points
(``sweep_point.lock``).  The kernel releases the lock when its holder exits
or is killed, however it dies, so a dead writer never blocks a folder; the
file names the holder (PID, host, since when) for the refusal's message,
and is removed when the holder is done.

One writer also within a process: a lock is held by one :class:`FolderLock`
object, and a second object of the same file, in this thread or another, is
refused as another process is (the lock is not re-entrant; a caller that holds
a folder's lock hands the object itself to the code that needs it).  The lock
file is never followed as a link (:func:`mdwrinkle.util.no_follow.open_member`):
a link or a hard link planted in its place is refused in one line, untouched.
"""

from __future__ import annotations

import contextlib
import json
import os
import socket
import threading
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX: folders are locked within this process only
    fcntl = None

from mdwrinkle.errors import FolderLocked
from mdwrinkle.util.no_follow import open_member, read_member

#: The largest lock file read for its holder's name (it holds a line of JSON).
HOLDER_BYTES = 4096


def lock_holder(folder: str | Path, name: str) -> dict:
    """What the lock file ``folder/name`` says about its holder (``pid``, ``host``,
    ``since``), or {} (no holder, a link, or an unreadable file)."""
    try:
        data = json.loads(read_member(Path(folder) / name, HOLDER_BYTES) or b"{}")
    except (OSError, ValueError):  # ParameterError (a link) is a ValueError
        return {}
    return data if isinstance(data, dict) else {}


#: Locks this process holds: absolute lock-file path -> the FolderLock holding it.
_HELD: dict[str, "FolderLock"] = {}
#: Guards :data:`_HELD` and the taking of a lock between this process's threads.
_GUARD = threading.Lock()


class FolderLock:
    """The exclusive lock ``folder/name``: :meth:`acquire`, :meth:`release`, or ``with``.

    The file is locked with ``fcntl.flock`` and holds ``{"pid", "host",
    "since"}`` of the holder; it is removed when its holder releases it, so a
    finished command leaves no lock file (one left by a killed holder is
    stale, and taken over).  A lock taken on a file that its holder removed in
    the meantime is dropped and taken again on the new file, so two processes
    never both hold a folder.  :meth:`acquire` on the object that holds the
    lock does nothing; any other object, in this process (another thread,
    another run) or another, is refused.

    Raises
    ------
    FolderLocked
        From :meth:`acquire` if another object or process holds the lock; the
        one-line message names the holder's PID and ``advice``.
    ParameterError
        From :meth:`acquire` if the lock file is a link (or not a plain file).
    """

    def __init__(self, folder: str | Path, name: str, advice: str = "wait until it has ended"):
        self.folder, self.name, self.advice = Path(folder), name, advice
        self.path = self.folder / name
        self.held = False
        self._fd: int | None = None

    def acquire(self) -> "FolderLock":
        if self.held:
            return self
        self.folder.mkdir(parents=True, exist_ok=True)
        key = os.path.abspath(self.path)
        with _GUARD:
            if key in _HELD:
                raise FolderLocked(f"{self.folder}: being run by PID {os.getpid()}, this process "
                                   f"(another run or thread of it holds the lock file "
                                   f"{self.path}: end or close that one first); {self.advice}")
            if fcntl is not None:
                fd = _locked_file(self.path, self.folder, self.name, self.advice)
                try:
                    os.ftruncate(fd, 0)
                    os.write(fd, json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                             "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}).encode())
                except BaseException:
                    os.close(fd)
                    raise
                self._fd = fd
            _HELD[key] = self
            self.held = True
        return self

    def release(self) -> None:
        if not self.held:
            return
        with _GUARD:
            self.held = False
            key = os.path.abspath(self.path)
            if _HELD.get(key) is self:
                del _HELD[key]
            fd, self._fd = self._fd, None
            if fd is None:  # pragma: no cover - not POSIX
                return
            with contextlib.suppress(FileNotFoundError):
                if os.path.samestat(os.fstat(fd), os.lstat(self.path)):
                    self.path.unlink()  # while still locked: nobody else can be using it
            os.close(fd)  # releases the lock

    def __enter__(self) -> "FolderLock":
        return self.acquire()

    def __exit__(self, *exc) -> None:
        self.release()


def folder_lock(folder: str | Path, name: str,
                advice: str = "wait until it has ended") -> FolderLock:
    """The lock ``folder/name`` (:class:`FolderLock`), to hold with ``with``."""
    return FolderLock(folder, name, advice)


def _locked_file(path: Path, folder: Path, name: str, advice: str) -> int:
    """A descriptor of ``path`` holding its exclusive lock (see :func:`folder_lock`)."""
    while True:
        fd = open_member(path, os.O_RDWR | os.O_CREAT, own=True, mode=0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            holder = lock_holder(folder, name)
            who = (f"PID {holder.get('pid')} on {holder.get('host')} since {holder.get('since')}"
                   if holder else "another process")
            raise FolderLocked(f"{folder}: being run by {who} (lock file {path}); {advice}") from None
        try:
            same = os.path.samestat(os.fstat(fd), os.lstat(path))
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)  # its holder removed the file after we opened it: try the new one

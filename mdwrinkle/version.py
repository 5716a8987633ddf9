"""The package's version (:data:`mdwrinkle.__version__`) and, in a source checkout, its git commit.

``summary.json`` (``versions``) and ``mdwrinkle --version`` carry both, so a
result names the code that made it even between releases.
"""

from __future__ import annotations

import functools
import subprocess
from pathlib import Path

from mdwrinkle import __version__

__all__ = ["git_commit", "version_text"]

#: The folder above the package: a source checkout's root.
SOURCE_ROOT = Path(__file__).resolve().parent.parent


def _git(*args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(SOURCE_ROOT), *args], capture_output=True,
                              text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@functools.lru_cache(maxsize=1)
def git_commit() -> dict[str, str | bool] | None:
    """``{"commit": sha, "modified": bool}`` of the checkout the package runs from, or None.

    None when the package is not in a git work tree of its own (an installed
    wheel, or git missing); a package inside some other repository is not
    credited with that repository's commit.  ``modified``: tracked files
    differ from the commit.
    """
    top = _git("rev-parse", "--show-toplevel")
    if top is None or Path(top).resolve() != SOURCE_ROOT:
        return None
    commit = _git("rev-parse", "HEAD")
    if not commit:
        return None
    status = _git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "modified": bool(status)}


def version_text() -> str:
    """``0.2.0`` or ``0.2.0 (git 1a2b3c4d5e6f, modified)``: what ``--version`` prints."""
    git = git_commit()
    if git is None:
        return __version__
    return f"{__version__} (git {git['commit'][:12]}{', modified' if git['modified'] else ''})"

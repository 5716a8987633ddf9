"""Timing helpers of the analysis scripts: wall clock of a call, of a process, and a mean.

Timings are wall clock on whatever else the machine runs; the scripts record the
load average next to them (:mod:`analysis.lib.machine`).
"""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path
from typing import Callable


def mean_ms(action: Callable[[], object], count: int) -> float:
    """Mean wall time of ``count`` calls of ``action`` (ms)."""
    started = time.perf_counter()
    for _ in range(count):
        action()
    return 1e3 * (time.perf_counter() - started) / count


def timed_call(action: Callable[[], object]) -> tuple[float, object]:
    """``(seconds, result)`` of one call of ``action``."""
    started = time.perf_counter()
    result = action()
    return time.perf_counter() - started, result


def timed_process(command: list[str], cwd: Path, env: dict | None = None) -> tuple[float, str]:
    """Wall seconds of a whole process (start-up included) and its stdout.

    ``env``: variables set on top of this process's environment.

    Raises
    ------
    RuntimeError
        The process exited with a status other than 0 (the end of its stderr in the message).
    """
    started = time.perf_counter()
    done = subprocess.run(command, cwd=cwd, capture_output=True, text=True,
                          env={**os.environ, **(env or {})})
    seconds = time.perf_counter() - started
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(map(str, command))} failed ({done.returncode}): {done.stderr[-2000:]}")
    return seconds, done.stdout

"""A stop asked for by a signal, seen inside long engine calls.

A run's signal handler (:class:`mdwrinkle.runner.shrink_run.GracefulStop`)
only runs between two Python bytecodes: a single call into OpenMM or a long
Newton, L-BFGS or conjugate-gradient loop would hide it for as long as the
call lasts.  So the handler also raises this process-wide flag
(:func:`request_stop`), and every long loop of an engine or a protocol calls
:func:`check` between its pieces (a chunk of time steps, a Newton iteration,
a CG iteration, a minimizer's report): once the flag is up,
:class:`StopRequested` leaves the step under way.  The step's stepper keeps
its last whole state (a completed look, or a whole number of time steps
behind it), so the run writes a checkpoint of its last completed step and a
rerun continues bit for bit.

:data:`CHUNK_SECONDS` is how long one piece of an engine call may last.
"""

from __future__ import annotations

__all__ = ["CHUNK_SECONDS", "StopRequested", "check", "clear", "request_stop", "requested"]

#: The longest piece of an engine call between two looks at the flag (seconds); a
#: signal is then honoured within about this time plus one checkpoint.
CHUNK_SECONDS = 0.2

#: The flag (a one-item list: set from a signal handler without any lock).
_FLAG = [False]


class StopRequested(Exception):
    """A signal asked the run to stop while a step was under way (:func:`check`).

    Not an error of the run: the run loop catches it, writes the checkpoint of
    its last completed step and ends as a stopped run
    (:class:`mdwrinkle.errors.Interrupted`).
    """


def request_stop() -> None:
    """Raise the flag (from a signal handler: no allocation, no lock taken)."""
    _FLAG[0] = True


def clear() -> None:
    """Lower the flag (when a run's handlers are restored)."""
    _FLAG[0] = False


def requested() -> bool:
    """Whether a stop has been asked for."""
    return _FLAG[0]


def check() -> None:
    """Raise :class:`StopRequested` if a stop has been asked for."""
    if _FLAG[0]:
        raise StopRequested("a stop was requested by a signal")

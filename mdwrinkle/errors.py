"""Exceptions that the command line turns into one-line messages."""


class MdwrinkleError(Exception):
    """Base class of every error mdwrinkle reports to a user without a traceback."""


class ParameterError(MdwrinkleError, ValueError):
    """A parameter (from a system file or Python) is unknown, mistyped or out of range.

    The message names the key (``section.key``) and the accepted values.
    """


class RunFailure(MdwrinkleError, RuntimeError):
    """A run stopped midway (NaN, minimizer failure, chains crossing, ...).

    Everything written before the failure is kept.  ``step_report`` (a
    :class:`~mdwrinkle.protocols.stepper.StepReport`, or None) is what the failed
    step cost, when the stepper knows it: the run records it in observables.csv.
    """

    def __init__(self, message: str = "", step_report=None):
        super().__init__(message)
        self.step_report = step_report

class FolderLocked(MdwrinkleError):
    """Another live process holds a folder's lock (:mod:`mdwrinkle.util.folder_lock`).

    The message names the holder's PID; nothing in the folder was touched.
    """


class Interrupted(KeyboardInterrupt):
    """The command was stopped by a signal (SIGINT or SIGTERM) and ended cleanly.

    ``signum`` is the signal; the command's exit status is ``128 + signum``.
    """

    def __init__(self, signum: int, message: str = ""):
        super().__init__(message)
        self.signum = signum


class Diverged(MdwrinkleError):
    """A run's state left any physical meaning (non-finite, or rings far larger than
    they started): the integration diverged.  Never an event; the run fails
    (exit 1) with everything written before kept."""


def describe_os_error(exc: OSError) -> str:
    """One line for an OSError: the path(s) it concerns and the system's reason."""
    reason = exc.strerror or str(exc) or type(exc).__name__
    paths = [str(p) for p in (exc.filename, exc.filename2) if p is not None]
    if not paths:
        return reason
    return f"{' -> '.join(paths)}: {reason}"

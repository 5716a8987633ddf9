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
    :class:`~mdwrinkle.steppers.base.StepReport`, or None) is what the failed
    step cost, when the stepper knows it: the run records it in observables.csv.
    """

    def __init__(self, message: str = "", step_report=None):
        super().__init__(message)
        self.step_report = step_report

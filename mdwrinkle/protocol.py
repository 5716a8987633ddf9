"""Former home of the run loop; kept so that ``from mdwrinkle.protocol import ...`` works.

The run is :mod:`mdwrinkle.run`; the protocols are :mod:`mdwrinkle.steppers`.
"""

from mdwrinkle.run import ShrinkRun, kick_every, number_of_steps, run_shrink
from mdwrinkle.steppers.quasistatic import PAPER_DELTA, TOLERANCE_FLOOR, automatic_tolerance

__all__ = ["PAPER_DELTA", "TOLERANCE_FLOOR", "ShrinkRun", "automatic_tolerance", "kick_every",
           "number_of_steps", "run_shrink"]

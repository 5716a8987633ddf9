"""Protocols: how the rings follow the shrink from one strain to the next.

Each ``protocol.kind`` is one :class:`~mdwrinkle.steppers.base.Stepper`
subclass in its own module; :data:`mdwrinkle.protocol.STEPPERS` maps the kind
to it.  Adding a protocol is a new module plus one line there.
"""

from __future__ import annotations

import importlib

import numpy as np

from mdwrinkle.parameters import SystemParameters
from mdwrinkle.protocol import STEPPERS
from mdwrinkle.steppers.base import StepReport, Stepper


def stepper_class(kind: str):
    """The stepper class (or factory) registered for ``protocol.kind``."""
    module, name = STEPPERS[kind].split(":")
    return getattr(importlib.import_module(module), name)


def make_stepper(system: SystemParameters, start: np.ndarray) -> Stepper:
    """The stepper of ``system.protocol.kind``, started from ``start`` at zero strain."""
    return stepper_class(system.protocol.kind)(system, start)


__all__ = ["STEPPERS", "StepReport", "Stepper", "make_stepper", "stepper_class"]

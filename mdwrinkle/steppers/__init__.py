"""Protocols: how the rings follow the shrink from one strain to the next.

Each ``protocol.kind`` is one :class:`~mdwrinkle.steppers.base.Stepper`
subclass in its own module; :data:`STEPPERS` maps the kind to it.  Adding a
protocol is a new module plus one line here (and the kind's name in
``mdwrinkle.parameters.PROTOCOL_KINDS``).
"""

from __future__ import annotations

import importlib

import numpy as np

from mdwrinkle.parameters import SystemParameters
from mdwrinkle.steppers.base import StepReport, Stepper

#: ``protocol.kind`` -> "module:callable" making its stepper (imported on first use):
#: a Stepper class, or a factory of one (finite_rate picks its scheme).
STEPPERS = {
    "quasistatic": "mdwrinkle.steppers.quasistatic:QuasiStaticStepper",
    "finite_rate": "mdwrinkle.steppers.finite_rate_implicit:finite_rate_stepper",
    "paper_cg": "mdwrinkle.steppers.paper_cg:PaperCGStepper",
}


def stepper_class(kind: str):
    """The stepper class (or factory) registered for ``protocol.kind``."""
    module, name = STEPPERS[kind].split(":")
    return getattr(importlib.import_module(module), name)


def make_stepper(system: SystemParameters, start: np.ndarray) -> Stepper:
    """The stepper of ``system.protocol.kind``, started from ``start`` at zero strain."""
    return stepper_class(system.protocol.kind)(system, start)


__all__ = ["STEPPERS", "StepReport", "Stepper", "make_stepper", "stepper_class"]

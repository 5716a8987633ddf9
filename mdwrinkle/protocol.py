"""The registry of protocols: ``protocol.kind`` -> the stepper that implements it.

The one list of protocols.  :data:`mdwrinkle.parameters.PROTOCOL_KINDS` (what
``protocol.kind`` accepts) and :func:`mdwrinkle.steppers.make_stepper` both
read it, so adding a protocol is a stepper module plus one line here
(``docs/architecture.md``).  This module imports nothing, so that the
parameters can read it.
"""

#: ``protocol.kind`` -> "module:callable" making its stepper (imported on first use):
#: a :class:`~mdwrinkle.steppers.base.Stepper` subclass, or a factory of one
#: (finite_rate picks its scheme, explicit or implicit).
STEPPERS = {
    "quasistatic": "mdwrinkle.steppers.quasistatic:QuasiStaticStepper",
    "finite_rate": "mdwrinkle.steppers.finite_rate_implicit:finite_rate_stepper",
    "paper_cg": "mdwrinkle.steppers.paper_cg:PaperCGStepper",
}

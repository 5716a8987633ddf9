"""Protocols: how the rings follow the shrink from one strain to the next.

Each ``protocol.kind`` is a package here (``quasistatic/``, ``finite_rate/``,
``paper_cg/``) holding its declaration (:class:`~mdwrinkle.protocols.protocol.Protocol`,
with its options), its stepper (a :class:`~mdwrinkle.protocols.stepper.Stepper`)
and its algorithms; :mod:`mdwrinkle.protocols.registry` lists them.
"""

from mdwrinkle.protocols.registry import get_protocol, make_stepper, protocol_kinds, register

__all__ = ["get_protocol", "make_stepper", "protocol_kinds", "register"]

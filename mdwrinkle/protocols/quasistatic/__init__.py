"""``protocol.kind = "quasistatic"``: shrink, then relax to a local minimum (the full minimization).

Holds its options (:mod:`.options`), its stepper (:mod:`.stepper`), the
relaxation of one step (:mod:`.relaxation`), the banded Newton minimizer
(:mod:`.newton`) and the softest Hessian modes of a state (:mod:`.softmode`).
"""

from __future__ import annotations

from typing import Any, Mapping

from mdwrinkle.protocols.protocol import Protocol
from mdwrinkle.protocols.quasistatic.options import QuasiStaticOptions


class QuasiStatic(Protocol):
    """The quasi-static protocol: a minimization after each shrink step of ``delta``."""

    kind = "quasistatic"
    options = QuasiStaticOptions
    default_delta = 1e-5  # the paper's shrink step
    stepper = "mdwrinkle.protocols.quasistatic.stepper:QuasiStaticStepper"

    def title(self, table: Mapping[str, Any]) -> str:
        return f"quasi-static (minimizer {table.get('minimizer')})"


    def refined_options(self, system, stepper: Mapping[str, Any]) -> dict[str, Any]:
        """Half the shrink step, ``delta / 2`` (the automatic tolerance does not depend on
        it: it is set by a paper-sized step)."""
        return {"delta": 0.5 * system.protocol.delta}


PROTOCOL = QuasiStatic()

"""``protocol.kind = "paper_cg"``: the paper's own relaxation, Numerical Recipes' conjugate gradients.

Holds its options (:mod:`.options`), its stepper (:mod:`.stepper`) and the
book's routines on plain callables (:mod:`.numerical_recipes`).
"""

from __future__ import annotations

from typing import Any, Mapping

from mdwrinkle.protocols.paper_cg.options import PaperCGOptions
from mdwrinkle.protocols.protocol import Protocol

#: ``protocol.ftol`` above which a run is warned about.  Measured (N = 24, R0 = 4,
#: delta = 1e-3, to strain 0.02; tests/test_paper_cg_stepper.py checks the first point):
#: CG stops after 1 iteration per step for every ftol >= 1e-4, leaving an RMS
#: residual force of 1.4e-2 against 1.4e-5 at the default 1e-10.
FTOL_LOOSE = 1e-5


class PaperCG(Protocol):
    """The paper's protocol: shrink by ``delta``, then frprmn to its stopping rule ``ftol``."""

    kind = "paper_cg"
    options = PaperCGOptions
    default_delta = 1e-5  # the paper's "typically 1e-5"
    stepper = "mdwrinkle.protocols.paper_cg.stepper:PaperCGStepper"

    def check_before_work(self, system) -> None:
        """``line_energy = "closed_form"`` needs a line energy from every term of ``[model.extra]``."""
        if system.protocol.options.line_energy == "closed_form" and system.model.extra.names:
            from mdwrinkle.model.line_energy import check_line_energies

            check_line_energies(system.model)

    def warnings(self, system) -> list[str]:
        ftol = system.protocol.options.ftol
        if ftol <= FTOL_LOOSE:
            return []
        return [f"protocol.ftol = {ftol:g} is too loose to relax: above {FTOL_LOOSE:g} CG stops "
                "after one iteration per step whatever the state (measured), so the rings are not "
                "relaxed; use ftol <= 1e-8"]

    def title(self, table: Mapping[str, Any]) -> str:
        return f"the paper's conjugate gradient (ftol = {table.get('ftol'):g})"


    def refined_options(self, system, stepper: Mapping[str, Any]) -> dict[str, Any]:
        """The stopping rule a hundred times tighter: ``ftol / 100``."""
        return {"ftol": system.protocol.options.ftol / 100.0}


PROTOCOL = PaperCG()

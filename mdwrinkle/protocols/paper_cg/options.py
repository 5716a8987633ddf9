"""``[protocol]`` keys of ``kind = "paper_cg"`` (:class:`PaperCGOptions`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from mdwrinkle.config.fields import POSITIVE, CheckedOnBuild, integer_at_least, one_of, param

#: Accepted values of ``protocol.line_search``: Numerical Recipes' line minimizers.
LINE_SEARCHES = ("linmin", "dlinmin")

#: Accepted values of ``protocol.line_energy``: how linmin's f1dim is evaluated.
LINE_ENERGIES = ("closed_form", "engine")

#: Accepted values of ``protocol.at_itmax``: a step that reaches ``itmax``.
AT_ITMAX = ("continue", "stop")


@dataclass(frozen=True)
class PaperCGOptions(CheckedOnBuild):
    """The paper's conjugate gradients after each shrink step (Numerical Recipes' frprmn)."""

    section: ClassVar[str] = "protocol"

    ftol: float = param(
        1e-10, POSITIVE,
        "paper_cg: Numerical Recipes' frprmn stopping rule 2|F_new - F_old| <= ftol (|F_new| + "
        "|F_old| + 1e-10) on the energy F of Eq. (sim)")
    line_search: str = param(
        "linmin", one_of(LINE_SEARCHES),
        "paper_cg: Numerical Recipes' line minimizer, 'linmin' (mnbrak + brent, energies only; "
        "the one the book's frprmn calls) or 'dlinmin' (mnbrak + dbrent, with derivatives)")
    line_energy: str = param(
        "closed_form", one_of(LINE_ENERGIES),
        "paper_cg: the energy along a line minimization, F(p + alpha xi): 'closed_form' "
        "(set up once per line from every term's own line energy, mdwrinkle.model.line_energy; "
        "the same values to round-off) or 'engine' (the book's f1dim: one engine call per point)")
    itmax: int = param(
        200, integer_at_least(1),
        "paper_cg: CG iterations allowed per shrink step (the book's frprmn ITMAX = 200)")
    at_itmax: str = param(
        "continue", one_of(AT_ITMAX),
        "paper_cg: a step that reaches itmax: 'continue' (the next shrink step starts where "
        "the CG stopped) or 'stop' (the run fails there, as the book's nrerror)")

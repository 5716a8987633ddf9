"""``[protocol]`` keys of ``kind = "quasistatic"`` (:class:`QuasiStaticOptions`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from mdwrinkle.config.fields import INT32_MAX, NON_NEGATIVE, POSITIVE, CheckedOnBuild, check, one_of, param

#: Accepted values of ``protocol.minimizer``.
MINIMIZERS = ("newton", "lbfgs")


@dataclass(frozen=True)
class QuasiStaticOptions(CheckedOnBuild):
    """How each shrink step is relaxed to a local minimum of Eq. (sim)."""

    section: ClassVar[str] = "protocol"

    tolerance: float = param(
        0.0, NON_NEGATIVE,
        "quasistatic: RMS residual force at which a step's minimization stops; 0 = automatic "
        "(tolerance_factor times the force a paper-sized step, delta = 1e-5, applies)")
    tolerance_factor: float = param(
        5e-3, POSITIVE, "quasistatic: automatic tolerance, as a fraction of 2 V2 a2_0 1e-5")
    max_residual_factor: float = param(
        10.0, POSITIVE,
        "quasistatic: a step fails when its maximum residual force exceeds this many tolerances")
    minimizer: str = param(
        "newton", one_of(MINIMIZERS),
        "quasistatic: 'newton' (damped Newton with the analytic banded Hessian, L-BFGS as "
        "fallback) or 'lbfgs' (OpenMM's LocalEnergyMinimizer); speeds in analysis/BENCHMARK.md")
    max_iterations: int = param(
        0, check(int, f"an integer >= 0 and <= {INT32_MAX} (OpenMM's limit)",
                 lambda v: 0 <= v <= INT32_MAX),
        "quasistatic: minimizer iterations per call; 0 = until converged")

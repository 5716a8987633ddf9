"""``[protocol]`` keys of ``kind = "finite_rate"`` (:class:`FiniteRateOptions`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from mdwrinkle.config.fields import NON_NEGATIVE, POSITIVE, CheckedOnBuild, one_of, param

#: Accepted values of ``protocol.scheme`` (time stepping of ``finite_rate``).
SCHEMES = ("auto", "explicit", "implicit")


@dataclass(frozen=True)
class FiniteRateOptions(CheckedOnBuild):
    """Overdamped relaxation dynamics while a2 shrinks at a constant rate."""

    section: ClassVar[str] = "protocol"

    rate: float = param(
        2e-4, POSITIVE, "finite_rate: strain per unit time (time in units of the mobility, 1)")
    dt: float = param(
        0.0, NON_NEGATIVE,
        "finite_rate: time step; 0 = automatic (explicit: 1 / lambda_max of the Hessian at the "
        "start; implicit: 0.2 / the circle's fastest growth rate at 2 s_c, never from max_strain)")
    scheme: str = param(
        "auto", one_of(SCHEMES),
        "finite_rate: 'explicit' Euler inside an OpenMM CustomIntegrator (dt < 2/lambda_max); "
        "'implicit': linearly implicit Euler (NumPy/SciPy), dt set by the wrinkles' growth "
        "rates; 'auto': the faster at equal events, implicit (analysis/BENCHMARK.md)")

"""What keeps an unstable integration from being read as physics.

* :func:`check_state`, after every step of a run and before the event
  detectors look: a state whose positions are not finite, or whose rings
  have left any sane size (a particle farther than :data:`SANE_SIZE` times
  the outer radius ``R0 + a3`` from the start's centre), is a diverged
  integration (:class:`~mdwrinkle.errors.Diverged`: the run fails, exit 1,
  everything written so far kept), never an event.  An energy that grows
  without bound (explicit Euler above its stability limit, a temperature far
  too high) does so by the positions running away, which this catches.
* :func:`system_warnings`, before a run: choices that validation accepts but
  that leave the model swamped (a temperature whose thermal motion is
  larger than what the event detectors read as a wrinkle) or unrelaxed (a
  ``paper_cg`` ``ftol`` so loose that CG stops after one iteration).
"""

from __future__ import annotations

import math

import numpy as np

from mdwrinkle.errors import Diverged
from mdwrinkle.parameters import SystemParameters

#: A sane state has every particle within this many outer radii ``R0 + a3`` of
#: the start's centre (the rings only shrink; a fold or a coil stays inside).
SANE_SIZE = 4.0

#: ``protocol.ftol`` above which ``paper_cg`` is warned about.  Measured (N = 24,
#: R0 = 4, delta = 1e-3, to strain 0.02; tests/test_reliability.py checks the
#: first point): CG stops after 1 iteration per step for every ftol >= 1e-4,
#: leaving an RMS residual force of 1.4e-2 against 1.4e-5 at the default 1e-10
#: (7 iterations per step); 1.75 iterations and 3.6e-3 at 1e-6.
FTOL_LOOSE = 1e-5


def insanity(positions: np.ndarray, system: SystemParameters) -> str | None:
    """What makes ``positions`` meaningless (non-finite, or a particle farther than
    ``SANE_SIZE (R0 + a3)`` from the origin, the start's centre), or None if sane."""
    model = system.model
    bound = SANE_SIZE * (model.R0 + model.a3)
    x, y = positions[:, 0], positions[:, 1]
    if (x * x + y * y).max() <= bound * bound:  # False for NaN: one test, after every step
        return None
    if not np.all(np.isfinite(positions)):
        return "the positions are no longer finite"
    largest = float(np.sqrt(np.max(np.einsum("ij,ij->i", positions, positions))))
    if largest > bound:
        return (f"a particle is at {largest:.3g} from the centre, beyond {SANE_SIZE:g} (R0 + a3) = "
                f"{bound:.3g}")
    return None


def check_state(positions: np.ndarray, system: SystemParameters, strain: float) -> None:
    """Refuse a state that has no physical meaning (see the module docstring).

    Raises
    ------
    Diverged
        If :func:`insanity` finds something.
    """
    what = insanity(positions, system)
    if what is None:
        return
    advice = ("a smaller protocol.dt or noise.temperature" if system.protocol.kind == "finite_rate"
              else "a smaller protocol.delta or noise amplitude")
    raise Diverged(f"strain {strain:.6g}: the integration diverged ({what}); not an event: "
                   f"the state has no physical meaning. Try {advice}")


def thermal_stretch(system: SystemParameters) -> float:
    """RMS thermal stretch of the softest spring, ``sqrt(kT / (2 V_min))``
    (equipartition for an energy ``V x^2``)."""
    model = system.model
    return math.sqrt(system.noise.temperature / (2.0 * min(model.V1, model.V2, model.V3)))


def thermal_drift(system: SystemParameters) -> float:
    """RMS drift of the rings' centre over the run, ``sqrt(2 kT t / N)`` with
    ``t = max_strain / rate`` (2N particles of mobility 1 in the plane)."""
    p = system.protocol
    time = p.max_strain / p.rate
    return math.sqrt(2.0 * system.noise.temperature * time / system.model.N)


def system_warnings(system: SystemParameters) -> list[str]:
    """One line per accepted choice that leaves the model swamped or unrelaxed."""
    p, noise, events = system.protocol, system.noise, system.events
    lines = []
    if p.kind == "finite_rate":
        threshold = events.onset_fraction * system.model.a3
        stretch, drift = thermal_stretch(system), thermal_drift(system)
        if stretch > threshold:
            lines.append(
                f"noise.temperature = {noise.temperature:g}: thermal motion swamps the model "
                f"(RMS thermal stretch of the softest spring {stretch:.3g} > the first-generation "
                f"threshold onset_fraction a3 = {threshold:.3g}): noise, not wrinkles, will be read")
        if drift > system.model.R0:
            lines.append(
                f"noise.temperature = {noise.temperature:g}: over the run (t = max_strain / rate "
                f"= {p.max_strain / p.rate:.3g}) the rings' centre drifts by about {drift:.3g}, "
                f"more than R0 = {system.model.R0:g}: the positions lose their precision")
    if p.kind == "paper_cg" and p.ftol > FTOL_LOOSE:
        lines.append(
            f"protocol.ftol = {p.ftol:g} is too loose to relax: above {FTOL_LOOSE:g} CG stops "
            "after one iteration per step whatever the state (measured), so the rings are not "
            "relaxed; use ftol <= 1e-8")
    return lines

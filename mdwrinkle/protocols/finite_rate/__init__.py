"""``protocol.kind = "finite_rate"``: overdamped relaxation dynamics while a2 shrinks at a rate.

Holds its options (:mod:`.options`), its two steppers (explicit Euler in
OpenMM, :mod:`.explicit_stepper`; linearly implicit Euler, :mod:`.implicit_stepper`)
and the integrators on the banded Hessian (:mod:`.integrators`).
"""

from __future__ import annotations

import math
from typing import Any, Mapping

from mdwrinkle.protocols.finite_rate.options import FiniteRateOptions
from mdwrinkle.protocols.protocol import Protocol


def thermal_stretch(system) -> float:
    """RMS thermal stretch of the softest spring, ``sqrt(kT / (2 V_min))``
    (equipartition for an energy ``V x^2``)."""
    model = system.model
    return math.sqrt(system.noise.temperature / (2.0 * min(model.V1, model.V2, model.V3)))


def thermal_drift(system) -> float:
    """RMS drift of the rings' centre over the run, ``sqrt(2 kT t / N)`` with
    ``t = max_strain / rate`` (2N particles of mobility 1 in the plane)."""
    p = system.protocol
    time = p.max_strain / p.options.rate
    return math.sqrt(2.0 * system.noise.temperature * time / system.model.N)


class FiniteRate(Protocol):
    """Overdamped dynamics ``x' = F(x)`` (plus noise) while ``s = rate t``; ``delta`` of strain
    between looks."""

    kind = "finite_rate"
    options = FiniteRateOptions
    default_delta = 5e-4  # the strain between two looks, apart from the time step
    stepper = "mdwrinkle.protocols.finite_rate.implicit_stepper:finite_rate_stepper"
    divergence_advice = "a smaller protocol.dt or noise.temperature"

    def check_before_work(self, system) -> None:
        """An explicit step above its stability limit, a run of too many time steps, or a
        time step the run cannot make work (too many steps per look; an implicit step
        that fails at the start: :func:`.integrators.check_time_step_before_work`)."""
        from mdwrinkle.protocols.finite_rate.explicit_stepper import requested_time_step
        from mdwrinkle.protocols.finite_rate.implicit_stepper import MAX_HALVINGS
        from mdwrinkle.protocols.finite_rate.integrators import check_time_step_before_work

        check_time_step_before_work(system, requested_time_step(system), MAX_HALVINGS)

    def warnings(self, system) -> list[str]:
        p, noise = system.protocol, system.noise
        threshold = system.events.onset_fraction * system.model.a3
        stretch, drift = thermal_stretch(system), thermal_drift(system)
        lines = []
        if stretch > threshold:
            lines.append(
                f"noise.temperature = {noise.temperature:g}: thermal motion swamps the model "
                f"(RMS thermal stretch of the softest spring {stretch:.3g} > the first-generation "
                f"threshold onset_fraction a3 = {threshold:.3g}): noise, not wrinkles, will be read")
        if drift > system.model.R0:
            lines.append(
                f"noise.temperature = {noise.temperature:g}: over the run (t = max_strain / rate "
                f"= {p.max_strain / p.options.rate:.3g}) the rings' centre drifts by about "
                f"{drift:.3g}, more than R0 = {system.model.R0:g}: the positions lose their precision")
        return lines

    def title(self, table: Mapping[str, Any]) -> str:
        dt = table.get("dt")
        return (f"finite rate {table.get('rate'):g} (strain per unit time), scheme "
                f"{table.get('scheme')}, " + (f"dt = {dt:g}" if dt else "dt automatic"))

    def describe_step(self, system, stepper: Mapping[str, Any]) -> str:
        """The rate and the time step that runs ("automatic" when ``protocol.dt = 0``; a dt
        asked for runs as asked: it is apart from ``delta``), and the strain between looks
        (``delta``; words of docs/glossary.md)."""
        p = system.protocol
        used = stepper["dt"]
        asked = "automatic" if p.options.dt == 0 else f"asked {p.options.dt:.4g}"
        text = f"rate = {p.options.rate:g}, time step dt = {used:.4g}"
        return (text if p.options.dt == used else f"{text} ({asked})") + \
            f", strain between looks = {p.delta:g}"


    def refined_options(self, system, stepper: Mapping[str, Any]) -> dict[str, Any]:
        """Half the time step that ran (an automatic dt: half the value it took), in the
        same scheme."""
        return {"dt": 0.5 * float(stepper["dt"]), "scheme": stepper["scheme"]}


PROTOCOL = FiniteRate()

"""``protocol.kind = "finite_rate"``: overdamped relaxation dynamics while a2 shrinks.

The rings are not relaxed to a minimum after each shrink; they follow the
gradient flow of Eq. (sim) with mobility 1 while the inner rest length
shrinks at a constant rate,

.. math::

    \\dot x = F(x; a_2(t)) + \\sqrt{2 k_B T}\\, \\xi(t), \\qquad
    a_2(t) = a_2^0 (1 - s(t)), \\quad s(t) = \\mathrm{rate}\\, t,

(overdamped Langevin; in the plane).  Time is in units of the mobility: a
mode whose Hessian eigenvalue is ``lambda`` relaxes (``lambda > 0``) or grows
(``lambda < 0``) as ``exp(-lambda t)``, which ``tests/test_finite_rate.py``
checks against :func:`mdwrinkle.stability.lowest_mode`.  The temperature
stands in for round-off: a noise of fixed ``kT`` gives the same physics at
any ``dt`` (``noise.temperature``; LAMMPS ``fix brownian`` with
``gamma_t = 1`` integrates the same equation).

Explicit Euler (``protocol.scheme = "explicit"``)::

    x <- x + dt F(x; a2) + sqrt(2 kT dt) xi,     then  a2 <- a2_0 (1 - rate dt k)

runs inside OpenMM as a ``CustomIntegrator`` (:func:`overdamped_integrator`),
which sets the context parameter a2 of the inner springs itself, so a whole
interval between two looks of the run is one ``integrator.step`` call with no
Python per step.  It is stable for ``dt < 2 / lambda_max``; ``dt = 0`` picks
``1 / lambda_max`` of the exact Hessian at the start
(:func:`automatic_time_step`).  The step is shortened so that a whole number
of steps spans each ``delta`` of strain (:func:`time_grid`); the run states
the ``dt`` it used.

Reproducibility: the integrator's random numbers come from
``noise.seed``; the checkpoint is OpenMM's own (``Context.createCheckpoint``:
positions, parameters, integrator globals and the random-number state), so a
resumed run on the same platform is bit-identical to an uninterrupted one.
On the Reference platform OpenMM draws from one generator per process,
seeded when a context is made: two finite-rate steppers stepped in turn in
one process share that stream (a run never does this; a sweep runs its
points one after the other).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import openmm

from mdwrinkle import reference
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.openmm_system import A2_PARAMETER, OpenMMRings
from mdwrinkle.parameters import INT32_MAX, MAX_STEPS, ModelParameters, SystemParameters
from mdwrinkle.stability import mode_eigenvalues
from mdwrinkle.steppers.base import StepReport, Stepper, residuals

#: Fraction of the explicit-Euler stability limit ``2 / lambda_max`` that the
#: automatic time step uses (1/2: ``dt = 1 / lambda_max``).
STABILITY_MARGIN = 0.5


def largest_eigenvalue(model: ModelParameters, strain: float = 0.0) -> float:
    """``lambda_max`` of the Hessian of Eq. (sim) at the circular state (exact, all modes)."""
    return float(np.nanmax(mode_eigenvalues(model, strain)))


def automatic_time_step(model: ModelParameters, lambda_max: float | None = None) -> float:
    """``STABILITY_MARGIN * 2 / lambda_max`` at the stress-free start (``lambda_max``
    computed unless given)."""
    lambda_max = largest_eigenvalue(model, 0.0) if lambda_max is None else lambda_max
    return STABILITY_MARGIN * 2.0 / lambda_max


def requested_time_step(system: SystemParameters, lambda_max: float | None = None) -> float:
    """The time step a finite-rate run asks for, before :func:`time_grid` fits it to
    ``delta``: ``protocol.dt``, or the scheme's automatic step; checked, so that
    nothing unstable or uncountable starts.

    Raises
    ------
    ParameterError
        Explicit Euler with ``protocol.dt >= 2 / lambda_max`` (its stability
        limit: the run would blow up, and the blow-up read as wrinkles); or a
        rate so small that the run needs more than ``2^31 - 1`` time steps per
        ``delta`` (OpenMM's ``step`` takes a C int) or ``2^63 - 1`` in all.
    """
    p = system.protocol
    if p.scheme == "explicit":
        lambda_max = largest_eigenvalue(system.model, 0.0) if lambda_max is None else lambda_max
        limit = 2.0 / lambda_max
        if p.dt >= limit:
            raise ParameterError(
                f"protocol.dt: got {p.dt!r}, at or above the stability limit of explicit Euler "
                f"2 / lambda_max = {limit:.4g} for this system; accepted: 0 < dt < {limit:.4g}, "
                f"0 (automatic: {STABILITY_MARGIN * limit:.4g}), or protocol.scheme = 'implicit'")
        wanted = p.dt if p.dt > 0 else automatic_time_step(system.model, lambda_max)
    else:
        from mdwrinkle import implicit

        wanted = p.dt if p.dt > 0 else implicit.automatic_time_step(system.model, p.rate, p.max_strain)
    per_delta = p.delta / (p.rate * wanted)
    total = per_delta * math.ceil(p.max_strain / p.delta)
    if not (per_delta <= INT32_MAX and total <= MAX_STEPS):
        lowest = max(p.delta / (INT32_MAX * wanted), p.max_strain / (MAX_STEPS * wanted))
        raise ParameterError(
            f"protocol.rate: got {p.rate!r}, for which the run needs {total:.3g} time steps of dt = "
            f"{wanted:.4g} ({per_delta:.3g} per delta); accepted: rate >= {lowest:.3g} (at most "
            f"{INT32_MAX} time steps per delta and {MAX_STEPS} in all), or a larger protocol.delta")
    return wanted


def time_grid(system: SystemParameters, dt: float | None = None) -> tuple[float, int]:
    """``(dt_used, steps_per_delta)``: the largest step ``<= dt`` (``protocol.dt``, or
    :func:`automatic_time_step` for 0) that puts a whole number of steps in each
    ``delta`` of strain, ``rate * dt_used * steps_per_delta = delta``."""
    p = system.protocol
    wanted = dt if dt is not None else (p.dt if p.dt > 0 else automatic_time_step(system.model))
    steps = max(1, math.ceil(p.delta / (p.rate * wanted) - 1e-9))
    return p.delta / (p.rate * steps), steps


def overdamped_integrator(model: ModelParameters, dt: float, rate: float, temperature: float,
                          seed: int) -> openmm.CustomIntegrator:
    """Explicit Euler-Maruyama for the overdamped flow, shrinking a2 as it goes.

    Globals (in the style of openmmtools' integrators):

    ``nstep``
        Steps taken since zero strain; the strain is ``rate_dt * nstep``.
    ``rate_dt``
        Strain per step, ``rate * dt``.
    ``a2_0``
        Inner rest length at zero strain.
    ``kT``
        Temperature of the noise.

    Per-dof ``plane`` is (1, 1, 0): the noise stays in the plane (the force
    has no z component), so z stays exactly 0.
    """
    integrator = openmm.CustomIntegrator(dt)
    integrator.addGlobalVariable("nstep", 0.0)
    integrator.addGlobalVariable("rate_dt", rate * dt)
    integrator.addGlobalVariable("a2_0", model.a2_0)
    integrator.addGlobalVariable("kT", temperature)
    integrator.addPerDofVariable("plane", 0.0)
    integrator.addComputePerDof("x", "x + dt*f + sqrt(2*kT*dt)*gaussian*plane")
    integrator.addComputeGlobal("nstep", "nstep + 1")
    integrator.addComputeGlobal(A2_PARAMETER, "a2_0*(1 - rate_dt*nstep)")
    integrator.setKineticEnergyExpression("0")  # an overdamped flow has none
    integrator.setRandomNumberSeed(seed)
    return integrator


class OverdampedStepper(Stepper):
    """What the finite-rate schemes share: the kind, no kicks, energies from the
    NumPy reference, and the stated choices."""

    kind = "finite_rate"
    work_unit = "time steps"
    takes_kicks = False
    #: ``protocol.scheme`` this stepper implements, and its integrator in words.
    scheme: str
    integrator_name: str

    def energy_terms(self) -> dict[str, float]:
        """Energy by term from the NumPy reference (parity-tested against OpenMM): an
        energy query of an OpenMM integrator's context shifts OpenMM's random-number
        stream on the Reference platform, which would make a run depend on how
        often it reports (tests/test_finite_rate.py)."""
        return reference.energy_terms(self.positions, self.model, self.a2)

    @staticmethod
    def refuse_kick(kick) -> None:
        if kick is not None:
            raise ValueError("finite_rate takes no kicks: its noise is noise.temperature")

    def describe(self) -> dict[str, Any]:
        p = self.system.protocol
        return {**super().describe(), "scheme": self.scheme, "dt": self.dt,
                "dt_requested": p.dt if p.dt > 0 else "automatic",
                "steps_per_delta": self.steps_per_delta, "rate": p.rate,
                "temperature": self.system.noise.temperature, "integrator": self.integrator_name}


class FiniteRateStepper(OverdampedStepper):
    """Explicit overdamped dynamics inside OpenMM (see the module docstring)."""

    scheme = "explicit"
    integrator_name = "OpenMM CustomIntegrator, Euler-Maruyama"

    def __init__(self, system: SystemParameters, start: np.ndarray):
        super().__init__(system, start)
        p = system.protocol
        self.lambda_max = largest_eigenvalue(system.model, 0.0)
        wanted = requested_time_step(system, self.lambda_max)
        self.dt, self.steps_per_delta = time_grid(system, wanted)
        self.rate_dt = p.delta / self.steps_per_delta
        # OpenMM's seed 0 means "pick one at random": shift so every seed is reproducible
        self.integrator = overdamped_integrator(system.model, self.dt, p.rate,
                                                system.noise.temperature, system.noise.seed + 1)
        self.rings = OpenMMRings(system.model, start, a2=system.model.a2_0, platform=p.platform,
                                 integrator=self.integrator)
        plane = [openmm.Vec3(1.0, 1.0, 0.0)] * (2 * system.model.N)
        self.integrator.setPerDofVariableByName("plane", plane)
        self._positions = np.array(start, dtype=float)
        self._failed = self._positions

    @property
    def positions(self) -> np.ndarray:
        return self._positions

    @property
    def step(self) -> int:
        """Time steps taken since zero strain."""
        return int(round(self.integrator.getGlobalVariableByName("nstep")))

    @property
    def strain(self) -> float:
        return self.rate_dt * self.step

    @property
    def a2(self) -> float:
        return self.rings.a2

    @property
    def time(self) -> float:
        """Time since zero strain, ``step * dt``."""
        return self.step * self.dt

    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        self.refuse_kick(kick)
        target = int(round(strain / self.rate_dt))
        steps = target - self.step
        if steps > 0:
            self.integrator.step(steps)
        positions, forces = self.rings.positions_and_forces()
        rms, fmax = residuals(forces)
        if not (np.all(np.isfinite(positions)) and np.isfinite(rms)):
            self._failed = positions
            raise RunFailure(f"strain {strain:.6g}: the positions or forces became NaN "
                             f"(dt = {self.dt:.4g}; a smaller protocol.dt may help)")
        self._positions = positions
        return StepReport(strain=self.strain, rms_force=rms, max_force=fmax, work=steps)

    def place(self, positions, strain, previous=None) -> None:
        step = int(round(strain / self.rate_dt))
        self.integrator.setGlobalVariableByName("nstep", float(step))
        self.rings.set_a2(self.model.a2_at(self.rate_dt * step))
        self.rings.set_positions(positions)
        self._positions = np.array(positions, dtype=float)

    def failed_positions(self) -> np.ndarray:
        return self._failed

    def state(self) -> dict[str, np.ndarray]:
        checkpoint = self.rings.context.createCheckpoint()
        return {"openmm_checkpoint": np.frombuffer(checkpoint, dtype=np.uint8),
                "positions": self._positions.copy()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self.rings.context.loadCheckpoint(np.asarray(state["openmm_checkpoint"], dtype=np.uint8).tobytes())
        self._positions = np.array(state["positions"], dtype=float)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "lambda_max_at_start": self.lambda_max}

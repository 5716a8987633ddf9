"""``protocol.kind = "finite_rate"``: overdamped relaxation dynamics while a2 shrinks.

The rings are not relaxed to a minimum after each shrink; they follow the
gradient flow of Eq. (sim) with mobility 1 while the inner rest length
shrinks at a constant rate,

.. math::

    \\dot x = F(x; a_2(t)) + \\sqrt{2 k_B T}\\, \\xi(t), \\qquad
    a_2(t) = a_2^0 (1 - s(t)), \\quad s(t) = \\mathrm{rate}\\, t,

(overdamped Langevin; in the plane).  Time is in units of the mobility: a
mode whose Hessian eigenvalue is ``lambda`` relaxes (``lambda > 0``) or grows
(``lambda < 0``) as ``exp(-lambda t)``, which ``tests/test_finite_rate_stepper.py``
checks against :func:`mdwrinkle.theory.stability.lowest_mode`.  The temperature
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
(:func:`automatic_time_step`).

The time step apart from the looks.  ``dt`` (or its automatic value) is set
by stability and accuracy alone; ``protocol.delta`` is only how often the
run looks at the rings (rows, spectra, events).  The dynamics steps on its
own time grid ``t_k = k dt`` whatever ``delta``, so ``delta`` changes no
trajectory (tests/test_finite_rate_stepper.py).  A look at strain ``s`` takes the engine
to the first step at or past ``s``, keeping the step before it, and the
state at ``s`` is the linear interpolation between those two steps (their
positions and forces; exact where a step lands on ``s``): the time-stepping
scheme's own first-order accuracy, no force evaluation beyond the steps'.
A look is then cheap, and several looks may fall within one step.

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
import time
from abc import abstractmethod
from typing import Any

import numpy as np
import openmm

from mdwrinkle.model.engine import make_engine
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.model.openmm_system import A2_PARAMETER
from mdwrinkle.config.schema import INT32_MAX, MAX_STEPS, ModelParameters, SystemParameters
from mdwrinkle.theory.stability import mode_eigenvalues
from mdwrinkle.protocols.stepper import StepReport, Stepper, residuals
from mdwrinkle.util import stop_flag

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


#: The longest linearly implicit step accepted, in units of ``1 / (eps lambda_max)``:
#: the Hessian's zero modes (rigid motions) come out of round-off as eigenvalues
#: of order ``-eps lambda_max``, and ``I + dt H`` must stay positive definite.
IMPLICIT_ROUNDOFF_MARGIN = 0.1


def requested_time_step(system: SystemParameters, lambda_max: float | None = None) -> float:
    """The time step of a finite-rate run: ``protocol.dt``, or the scheme's automatic
    step; set by stability and accuracy alone, never by ``protocol.delta`` (module
    docstring); checked, so that nothing unstable or uncountable starts.

    Raises
    ------
    ParameterError
        Explicit Euler with ``protocol.dt >= 2 / lambda_max`` (its stability
        limit: the run would blow up, and the blow-up read as wrinkles); or a
        rate so small that the run needs more than ``2^31 - 1`` time steps per
        ``delta`` (OpenMM's ``step`` takes a C int) or ``2^63 - 1`` in all; or
        an implicit step longer than :data:`IMPLICIT_ROUNDOFF_MARGIN` ``/ (eps
        lambda_max)`` (a vanishing rate's automatic step).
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
        from mdwrinkle.protocols.finite_rate import integrators as implicit

        wanted = p.dt if p.dt > 0 else implicit.automatic_time_step(system.model, p.rate)
        lambda_max = largest_eigenvalue(system.model, 0.0) if lambda_max is None else lambda_max
        longest = IMPLICIT_ROUNDOFF_MARGIN / (np.finfo(float).eps * lambda_max)
        if wanted > longest:
            key = "protocol.dt" if p.dt > 0 else "protocol.rate"
            got = p.dt if p.dt > 0 else p.rate
            raise ParameterError(
                f"{key}: got {got!r}, for which the implicit step is dt = {wanted:.3g}: beyond "
                f"{longest:.3g} = {IMPLICIT_ROUNDOFF_MARGIN:g} / (eps lambda_max), the round-off "
                "of the Hessian's zero modes makes I + dt H indefinite; accepted: a dt or a rate "
                f"giving dt <= {longest:.3g}")
    per_delta = p.delta / (p.rate * wanted)
    total = per_delta * math.ceil(p.max_strain / p.delta)
    if not (per_delta <= INT32_MAX and total <= MAX_STEPS):
        lowest = max(p.delta / (INT32_MAX * wanted), p.max_strain / (MAX_STEPS * wanted))
        raise ParameterError(
            f"protocol.rate: got {p.rate!r}, for which the run needs {total:.3g} time steps of dt = "
            f"{wanted:.4g} ({per_delta:.3g} per delta); accepted: rate >= {lowest:.3g} (at most "
            f"{INT32_MAX} time steps per delta and {MAX_STEPS} in all), or a larger protocol.delta")
    return wanted


#: Time steps of the first ``integrator.step`` call of a run (:meth:`FiniteRateStepper.take_steps`).
FIRST_CHUNK = 256


def next_chunk(count: int, seconds: float, chunk: int) -> int:
    """The steps of the next ``integrator.step`` call after ``count`` steps took ``seconds``:
    aimed at :data:`~mdwrinkle.util.stop_flag.CHUNK_SECONDS`, at most doubling at a time (a
    short call, the tail of a look, says little), at least one, at most ``2^31 - 1``."""
    if seconds <= 0.0 or count <= 0:
        return min(INT32_MAX, 2 * chunk) if count >= chunk else chunk
    aimed = int(count * stop_flag.CHUNK_SECONDS / seconds)
    if count < chunk:  # a tail: only shrink on its evidence
        return max(1, min(chunk, aimed))
    return max(1, min(INT32_MAX, 2 * chunk, aimed))


#: A look lands on an engine step when their strains agree within this fraction
#: of the strain per step (round-off of ``k * rate * dt``).
LANDING_SLACK = 1e-9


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
    """What the finite-rate schemes share: the kind, no kicks, the stated choices, and the looks between time steps
    (module docstring: an engine steps on its own grid, a look interpolates).

    A scheme implements :meth:`engine_strain`, :meth:`take_steps` and
    :meth:`engine_state`, and sets ``dt`` and ``rate_dt`` (strain per step).
    """

    kind = "finite_rate"
    work_unit = "time steps"
    takes_kicks = False
    #: ``protocol.scheme`` this stepper implements, and its integrator in words.
    scheme: str
    integrator_name: str
    #: How a look between two time steps is made, in words (``summary.json`` ``stepper``).
    LANDING = ("linear interpolation of positions and forces between the time steps just "
               "before and at or after each look (exact where a step lands on it)")

    def __init__(self, system: SystemParameters, start: np.ndarray, engine=None):
        super().__init__(system, start, engine=engine)
        self._strain = 0.0
        #: ``(strain, positions, forces)`` of the engine's last step, and of the step before.
        self._ahead: tuple[float, np.ndarray, np.ndarray] | None = None
        self._behind: tuple[float, np.ndarray, np.ndarray] | None = None
        self._positions = np.array(start, dtype=float)

    # ------------------------------------------------------------ the engine
    @abstractmethod
    def engine_strain(self) -> float:
        """Strain of the engine's current step."""

    @abstractmethod
    def take_steps(self, n: int) -> None:
        """Take ``n`` time steps (RunFailure on a failure)."""

    @abstractmethod
    def engine_state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """``(strain, positions, forces)`` of the engine's current step, its forces from the
        evaluation the next step uses (RunFailure if not finite)."""

    # ------------------------------------------------------------ the looks
    @property
    def positions(self) -> np.ndarray:
        return self._positions

    @property
    def strain(self) -> float:
        return self._strain

    @property
    def time(self) -> float:
        """Time since zero strain, ``strain / rate``."""
        return self._strain / self.system.protocol.rate

    def steps_to(self, strain: float) -> int:
        """Steps from the engine's current step to the first at or past ``strain``."""
        ahead = (strain - self.engine_strain()) / self.rate_dt
        return max(0, math.ceil(ahead - LANDING_SLACK))

    def reach(self, strain: float) -> int:
        """Step the engine to the first step at or past ``strain``, keeping the one before;
        returns the steps taken."""
        steps = self.steps_to(strain)
        lands = abs(self.engine_strain() + steps * self.rate_dt - strain) <= LANDING_SLACK * self.rate_dt
        if steps > 0 and lands:  # no step before it needed (nor its forces: OpenMM's are not reused)
            self.take_steps(steps)
            self._behind, self._ahead = None, self.engine_state()
        elif steps > 0:
            self.take_steps(steps - 1)
            self._behind = self.engine_state()
            self.take_steps(1)
            self._ahead = self.engine_state()
        elif self._ahead is None:
            self._ahead = self.engine_state()
        return steps

    def advance(self, strain: float, kick: np.ndarray | None = None) -> StepReport:
        self.refuse_kick(kick)
        work = self.reach(strain)
        s1, x1, f1 = self._ahead
        if self._behind is None or abs(s1 - strain) <= LANDING_SLACK * self.rate_dt:
            positions, forces = x1, f1
        else:
            s0, x0, f0 = self._behind
            w = (strain - s0) / (s1 - s0)
            positions, forces = x0 + w * (x1 - x0), f0 + w * (f1 - f0)
        self._positions, self._strain = positions, float(strain)
        rms, fmax = residuals(forces)
        return StepReport(strain=self._strain, rms_force=rms, max_force=fmax, work=work)

    def look_state(self) -> dict[str, np.ndarray]:
        """The look and the two engine steps around it, for a checkpoint."""
        out = {"look_strain": np.array(self._strain), "look_positions": self._positions.copy()}
        for name, held in (("ahead", self._ahead), ("behind", self._behind)):
            if held is not None:
                out[f"{name}_strain"] = np.array(held[0])
                out[f"{name}_positions"], out[f"{name}_forces"] = held[1].copy(), held[2].copy()
        return out

    def restore_look(self, state: dict[str, np.ndarray]) -> None:
        """Continue from a :meth:`look_state`."""
        self._strain = float(state["look_strain"])
        self._positions = np.array(state["look_positions"], dtype=float)
        self._ahead, self._behind = (
            (float(state[f"{name}_strain"]), np.array(state[f"{name}_positions"], dtype=float),
             np.array(state[f"{name}_forces"], dtype=float))
            if f"{name}_strain" in state else None for name in ("ahead", "behind"))

    def place_look(self, positions: np.ndarray, strain: float) -> None:
        """After the engine was placed at ``strain`` holding ``positions``."""
        self._strain, self._positions = float(strain), np.array(positions, dtype=float)
        self._behind, self._ahead = None, self.engine_state()

    # ------------------------------------------------------------ the rest

    @staticmethod
    def refuse_kick(kick) -> None:
        if kick is not None:
            raise ValueError("finite_rate takes no kicks: its noise is noise.temperature")

    def describe(self) -> dict[str, Any]:
        p = self.system.protocol
        return {**super().describe(), "scheme": self.scheme, "dt": self.dt,
                "dt_requested": p.dt if p.dt > 0 else "automatic",
                "time_steps_per_look": p.delta / self.rate_dt, "looks": self.LANDING,
                "rate": p.rate, "temperature": self.system.noise.temperature,
                "integrator": self.integrator_name}


class FiniteRateStepper(OverdampedStepper):
    """Explicit overdamped dynamics inside OpenMM (see the module docstring)."""

    scheme = "explicit"
    integrator_name = "OpenMM CustomIntegrator, Euler-Maruyama"

    def __init__(self, system: SystemParameters, start: np.ndarray):
        p = system.protocol
        self.lambda_max = largest_eigenvalue(system.model, 0.0)
        self.dt = requested_time_step(system, self.lambda_max)
        self.rate_dt = p.rate * self.dt
        # OpenMM's seed 0 means "pick one at random": shift so every seed is reproducible
        self.integrator = overdamped_integrator(system.model, self.dt, p.rate,
                                                system.noise.temperature, system.noise.seed + 1)
        # the integrator's context is the run's engine (its energy queries keep the noise
        # stream: mdwrinkle.model.engine.OpenMMEngine)
        super().__init__(system, start, engine=make_engine(
            system, integrator=self.integrator, positions=start, a2=system.model.a2_0))
        #: The engine's OpenMM context, stepped by the integrator.
        self.rings = self.engine.rings
        plane = [openmm.Vec3(1.0, 1.0, 0.0)] * (2 * system.model.N)
        self.integrator.setPerDofVariableByName("plane", plane)
        self._failed = self._positions
        #: Time steps of one ``integrator.step`` call (:meth:`take_steps`), adapted so that a
        #: call lasts about :data:`~mdwrinkle.util.stop_flag.CHUNK_SECONDS`.
        self.chunk = FIRST_CHUNK

    @property
    def step(self) -> float:
        """Time steps taken since zero strain (not a whole number after :meth:`place`)."""
        return self.integrator.getGlobalVariableByName("nstep")

    def engine_strain(self) -> float:
        return self.rate_dt * self.step

    def take_steps(self, n: int) -> None:
        """``n`` time steps in calls of :attr:`chunk` steps, looking at the stop flag between
        two (:mod:`mdwrinkle.util.stop_flag`: a signal is honoured within about
        ``CHUNK_SECONDS``); the trajectory is the same however the steps are split."""
        while n > 0:
            count = min(n, self.chunk)
            started = time.perf_counter()
            self.integrator.step(count)
            n -= count
            self.chunk = next_chunk(count, time.perf_counter() - started, self.chunk)
            if n > 0:
                stop_flag.check()

    def engine_state(self) -> tuple[float, np.ndarray, np.ndarray]:
        positions, forces = self.rings.positions_and_forces()
        if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(forces))):
            self._failed = positions
            raise RunFailure(f"strain {self.engine_strain():.6g}: the positions or forces became "
                             f"NaN (dt = {self.dt:.4g}; a smaller protocol.dt may help)")
        return self.engine_strain(), positions, forces

    def place(self, positions, strain, previous=None) -> None:
        self.integrator.setGlobalVariableByName("nstep", float(strain) / self.rate_dt)
        self.rings.set_a2(self.model.a2_at(float(strain)))
        self.rings.set_positions(positions)
        self.place_look(positions, strain)

    def failed_positions(self) -> np.ndarray:
        return self._failed

    def state(self) -> dict[str, np.ndarray]:
        checkpoint = self.rings.context.createCheckpoint()
        return {"openmm_checkpoint": np.frombuffer(checkpoint, dtype=np.uint8), **self.look_state()}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        self.rings.context.loadCheckpoint(np.asarray(state["openmm_checkpoint"], dtype=np.uint8).tobytes())
        self.restore_look(state)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "lambda_max_at_start": self.lambda_max}

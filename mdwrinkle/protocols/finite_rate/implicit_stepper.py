"""``protocol.kind = "finite_rate"`` with ``protocol.scheme = "implicit"`` (or ``"auto"``).

The same overdamped flow as :mod:`mdwrinkle.protocols.finite_rate.explicit_stepper`, stepped
by linearly implicit Euler (:class:`mdwrinkle.protocols.finite_rate.integrators.LinearlyImplicitStepper`,
NumPy/SciPy: a banded Cholesky of ``I + dt H`` per step), whose step is set
by the growth rates of the wrinkles, not by the stiff springs: ``dt = 0``
picks :func:`mdwrinkle.protocols.finite_rate.integrators.automatic_time_step`
(``dt sigma_h = 0.2``, ``sigma_h`` the circle's fastest growth rate at the horizon
``2 s_c``), whatever ``protocol.delta``: a look between two steps interpolates
(:class:`~mdwrinkle.protocols.finite_rate.explicit_stepper.OverdampedStepper`).
That automatic step is a property of the model and the rate alone, never of
``protocol.max_strain`` nor of how often the run looks, reports or checkpoints: two
runs that differ only there take the same steps and the same noise, and agree bit for
bit up to the smaller ``max_strain`` (tests/test_invariance.py).
Its noise stream is NumPy's (``PCG64(noise.seed)``), not OpenMM's, so the
two schemes give different realizations of the same physics.

Shorter steps where the wrinkles outgrow the step.  The automatic step is set
by the circle's growth rates; a fold after the first generation can grow
faster, until ``dt`` times its rate reaches 1 and ``I + dt H`` stops being
positive definite.  The steps of the look where that happens are then redone
from the engine's step where they began with half the step (and the rest of the run keeps it), up to
:data:`MAX_HALVINGS` times; ``summary.json`` ``stepper.dt_reductions`` lists
where.  The noise stream continues, so the run stays reproducible and a
resumed run is bit-identical.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np

from mdwrinkle.protocols.finite_rate import integrators as implicit
from mdwrinkle.errors import RunFailure
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.protocols.stepper import Stepper
from mdwrinkle.protocols.finite_rate.explicit_stepper import FiniteRateStepper, OverdampedStepper, requested_time_step


#: Refactor ``I + dt H`` every this many steps: chosen to move no event by more
#: than 0.0002 of strain against refactoring at every step (analysis/BENCHMARK.md).
JACOBIAN_EVERY = 5

#: Times the step may be halved where ``I + dt H`` loses positive definiteness.
MAX_HALVINGS = 8

#: With ``[model.extra.excluded_volume]``: the largest move of a particle in one step,
#: in units of its sigma (the repulsion is resolved over several steps).
CONTACT_RESOLUTION = 0.25


class ImplicitFiniteRateStepper(OverdampedStepper):
    """Linearly implicit Euler for the finite-rate shrink (see the module docstring)."""

    scheme = "implicit"
    integrator_name = "linearly implicit Euler (NumPy/SciPy banded Cholesky), forces from the engine"
    #: The time stepper of a segment (one dt), and how often a segment may be redone with dt / 2.
    integrator_class = implicit.LinearlyImplicitStepper
    max_halvings = MAX_HALVINGS

    def __init__(self, system: SystemParameters, start: np.ndarray):
        super().__init__(system, start)
        volume = system.model.extra.excluded_volume
        #: Where a term acts (a contact) every step refactors (the integrator's
        #: jacobian_every); with the excluded volume a step may move no particle by more
        #: than CONTACT_RESOLUTION sigma (else the interval is redone with dt / 2).
        self.jacobian_every = JACOBIAN_EVERY
        self.max_displacement = None if volume is None else CONTACT_RESOLUTION * volume.sigma
        dt = requested_time_step(system)
        self.dt_reductions: list[dict[str, float]] = []
        self._segment(0.0, dt, start, rng_state=None)

    def _segment(self, strain: float, dt: float, positions: np.ndarray, rng_state) -> None:
        """Start a time stepper (:attr:`integrator_class`) at ``strain`` with step ``dt``."""
        p = self.system.protocol
        self.dt, self.rate_dt = dt, p.rate * dt
        self.segment_start = float(strain)
        self.integrator = self.integrator_class(
            self.model, positions, rate=p.rate, dt=dt, temperature=self.system.noise.temperature,
            seed=self.system.noise.seed, jacobian_every=self.jacobian_every, strain_offset=strain,
            engine=self.engine, max_displacement=self.max_displacement)
        if rng_state is not None:
            state = self.integrator.state()
            state["rng_state"] = rng_state
            self.integrator.restore(state)

    def engine_strain(self) -> float:
        return self.integrator.strain

    def take_steps(self, n: int) -> None:
        self.integrator.advance(n)

    def engine_state(self) -> tuple[float, np.ndarray, np.ndarray]:
        return self.integrator.strain, self.integrator.positions, self.integrator.forces()

    def reach(self, strain: float) -> int:
        """:meth:`OverdampedStepper.reach`, halving the step where ``I + dt H`` stops being
        positive definite (module docstring)."""
        before = self.integrator.state()
        while True:
            try:
                return super().reach(strain)
            except RunFailure:
                if len(self.dt_reductions) >= self.max_halvings:
                    raise
                start = self.strain_of(before)
                self.dt_reductions.append({"strain": start, "dt": self.dt / 2})
                self._segment(start, self.dt / 2, np.array(before["positions"]), before["rng_state"])
                before = self.integrator.state()

    def strain_of(self, state: dict[str, np.ndarray]) -> float:
        """Strain of a time-stepper state of the current segment."""
        return self.segment_start + self.rate_dt * int(state["step"])

    def place(self, positions, strain, previous=None) -> None:
        self._segment(float(strain), self.dt, np.array(positions, dtype=float),
                      self.integrator.state()["rng_state"])
        self.place_look(positions, strain)

    def state(self) -> dict[str, np.ndarray]:
        return {**self.integrator.state(), **self.look_state(),
                "segment": np.array([self.segment_start, self.dt]),
                "dt_reductions": np.array(json.dumps(self.dt_reductions))}

    def restore(self, state: dict[str, np.ndarray]) -> None:
        start, dt = (float(v) for v in state["segment"])
        self.dt_reductions = json.loads(str(state["dt_reductions"]))
        self._segment(start, dt, np.array(state["positions"]), None)
        self.integrator.restore({k: v for k, v in state.items() if k not in ("segment", "dt_reductions")})
        self.restore_look(state)

    def describe(self) -> dict[str, Any]:
        return {**super().describe(), "jacobian_every": self.jacobian_every,
                "max_displacement": self.max_displacement,
                "dt_reductions": self.dt_reductions}


class ReferenceExplicitStepper(ImplicitFiniteRateStepper):
    """Explicit Euler in NumPy (:class:`mdwrinkle.protocols.finite_rate.integrators.ExplicitEulerStepper`): the
    explicit scheme where the engine is the NumPy reference (``protocol.engine =
    "reference"``), which cannot run OpenMM's integrator.  Same equation, time step
    (:func:`~mdwrinkle.protocols.finite_rate.explicit_stepper.requested_time_step`) and looks as
    :class:`~mdwrinkle.protocols.finite_rate.explicit_stepper.FiniteRateStepper`; its noise stream is
    NumPy's.  No step halving (as the OpenMM scheme: a NaN fails the run)."""

    scheme = "explicit"
    integrator_name = "explicit Euler-Maruyama (NumPy), forces from the engine"
    integrator_class = implicit.ExplicitEulerStepper
    max_halvings = 0


def finite_rate_stepper(system: SystemParameters, start: np.ndarray) -> Stepper:
    """The finite-rate stepper of ``protocol.scheme``: explicit (OpenMM's integrator on the
    engine's context; NumPy explicit Euler for the reference engine) or implicit."""
    if system.protocol.scheme in ("implicit", "auto"):
        return ImplicitFiniteRateStepper(system, start)
    if system.protocol.engine == "reference":
        return ReferenceExplicitStepper(system, start)
    return FiniteRateStepper(system, start)

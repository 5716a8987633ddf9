"""Stiffness-aware finite-rate stepping: linearly implicit Euler on Eq. (sim).

The finite-rate shrink is the overdamped Langevin flow of the
energy F of Eq. (sim) (section "Second Generation Wrinkling" of the paper),

.. math::

    \\dot x = -\\nabla F(x; a_2(t)) + \\sqrt{2 k T}\\, \\xi(t), \\qquad
    a_2(t) = a_{2,0} (1 - r t),

mobility 1.  Explicit Euler is stable only for ``dt < 2 / lambda_max`` with
``lambda_max ~ 4 V1 + ...`` the stiffest spring's Hessian eigenvalue (about
400 with V1 = 50, so ``dt < 0.005``), while the wrinkles grow at rates
``-lambda(n) ~ 1e-3 .. 1``.  The linearly implicit (Rosenbrock, or
semi-implicit) Euler step

.. math::

    (I + \\Delta t\\, H(x_k))\\, \\Delta x = \\Delta t\\, F(x_k; a_{2,k})
        + \\sqrt{2 k T \\Delta t}\\, \\xi_k

with ``H`` the analytic Hessian of Eq. (sim) (:mod:`mdwrinkle.model.hessian`) is stable for
every stable mode whatever ``dt`` (the amplification of a mode of eigenvalue
``lambda >= 0`` is ``1 / (1 + dt lambda)``), exact to first order for the
slow ones, and grows an unstable mode by ``1 / (1 - dt sigma)`` per step,
``sigma = -lambda``: the relative error of the growth rate is about
``dt sigma / 2``.  The step must keep ``I + dt H`` positive definite
(``dt sigma < 1`` for every unstable mode; beyond it the scheme would damp or
flip the fastest-growing mode), which :class:`LinearlyImplicitStepper`
checks at every factorization.

Cost.  ``H`` is cyclic banded, and folded into a plain band
(:class:`mdwrinkle.model.hessian.RingHessian`, the one place of its blocks);
``I + dt H`` is then factored by LAPACK's banded Cholesky (``pbtrf``) in
``O(N)`` per step.  See analysis/BENCHMARK.md for the measured
choice against :func:`scipy.sparse.linalg.splu`.

Forces: from the run's engine (:mod:`mdwrinkle.model.engine`, one OpenMM context or
the NumPy reference), one evaluation per step; the Hessian of ``I + dt H`` is
the analytic NumPy one whatever the engine.

Noise: a :class:`numpy.random.Generator` on ``PCG64(seed)``, one
``standard_normal((2N, 2))`` draw per step; the same seed gives
bit-identical runs, and :meth:`LinearlyImplicitStepper.state` /
:meth:`~LinearlyImplicitStepper.restore` continue bit for bit.
"""

from __future__ import annotations

import json
import math

import numpy as np
import scipy.linalg

from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.util import stop_flag
from mdwrinkle.util.blas_threads import one_blas_thread  # LAPACK's banded Cholesky is sequential
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.model.terms.registry import shared_terms_of
from mdwrinkle.model.hessian import RingHessian, hessian  # noqa: F401 (the Hessian of the steps; old path)


#: Name of the scheme, stored in :meth:`LinearlyImplicitStepper.state`.
SCHEME = "linearly_implicit_euler"

#: Automatic step: ``dt sigma_h = ACCURACY``, ``sigma_h`` the fastest growth rate of the
#: circle at the horizon :func:`time_step_horizon` (relative growth-rate error of every mode
#: up to the horizon at most ``ACCURACY / 2``); see :func:`automatic_time_step` and
#: analysis/REPORT.md "Convergence" (``python -m analysis.convergence``).
ACCURACY = 0.2

#: Automatic step: the horizon is this multiple of the linear onset ``s_c``
#: (:func:`mdwrinkle.theory.stability.linear_onset`): the events of a finite-rate run
#: (first generation, second generation, breakdown) lie between ``s_c`` and about
#: ``2 s_c`` (the default system: s_c = 0.089, breakdown 0.168).
HORIZON_FACTOR = 2.0

#: Automatic step: at most this strain per step (a tenth of the events' 1e-3 resolution).
MAX_STRAIN_PER_STEP = 1e-4



def time_step_horizon(model: ModelParameters) -> float | None:
    """The strain at which the automatic step reads the growth rates: a property of the model.

    ``HORIZON_FACTOR * s_c`` (at most halfway from ``s_c`` to 1), with ``s_c`` the
    linear onset of the circle searched over the whole range ``(0, 0.99]``
    (:func:`mdwrinkle.theory.stability.linear_onset`), never up to
    ``protocol.max_strain``: where a run stops changes no step of it.  None if the circle
    stays stable up to 0.99.
    """
    from mdwrinkle.theory.stability import linear_onset

    onset = linear_onset(model).onset_strain
    if onset is None:
        return None
    return min(HORIZON_FACTOR * onset, 0.5 * (1.0 + onset))


def automatic_time_step(model: ModelParameters, rate: float, accuracy: float = ACCURACY) -> float:
    """The linearly implicit step that the accuracy, not the springs, sets; chosen from
    the model and the rate alone (never from ``protocol.max_strain`` or the looks).

    ``dt = accuracy / sigma_h``, ``sigma_h`` the fastest growth rate of the
    circular state at the horizon ``s_h = 2 s_c`` (:func:`time_step_horizon`;
    minus the lowest eigenvalue of :func:`mdwrinkle.theory.stability.dispersion`,
    which grows with the strain, so it bounds the rates met before it), and at most
    ``MAX_STRAIN_PER_STEP / rate``.

    Why it converges.  The scheme is first order: a mode growing at ``sigma`` has its
    rate off by about ``dt sigma / 2 <= accuracy / 2`` up to the horizon, and an event
    read where a mode reaches a threshold moves by about
    ``dt sigma_e (s_e - s_c) / 6`` of strain (the growth-rate error integrated from
    ``s_c``, over the growth rate at the event ``s_e``): linear in ``dt``, so the events
    tend to their ``dt -> 0`` limit as ``accuracy -> 0``; ``accuracy`` sets how close.
    ``I + dt H`` stays positive definite on the circle up to the horizon
    (``dt sigma < 1``); past it (a run beyond ``2 s_c``, or a fold growing faster than
    the circle) the stepper halves ``dt`` where needed
    (:mod:`mdwrinkle.protocols.finite_rate.implicit_stepper`).  For the default system
    (rate 2e-4, ``s_c = 0.0892``, ``s_h = 0.178``, ``sigma_h = 0.726``) this is
    dt = 0.274; analysis/REPORT.md "Convergence" measures its events against smaller
    steps and explicit Euler.

    Raises
    ------
    ParameterError
        If ``rate <= 0`` or ``accuracy <= 0``.
    """
    from mdwrinkle.theory.stability import dispersion

    rate = _positive("protocol.rate", rate)
    accuracy = _positive("accuracy", accuracy)
    limit = MAX_STRAIN_PER_STEP / rate
    horizon = time_step_horizon(model)
    if horizon is None:
        return limit
    sigma = -float(np.nanmin(dispersion(model, horizon)))
    return min(limit, accuracy / sigma) if sigma > 0 else limit


#: The most time steps between two looks of a run (``protocol.delta / (rate dt)``) that a
#: run accepts before work: the default explicit run takes about 1e3, its implicit run
#: about 10; at 1e7 a look already lasts minutes (a signal is still honoured within a
#: second: :mod:`mdwrinkle.util.stop_flag`).
MAX_STEPS_PER_LOOK = 10**7


def start_factorizes(model: ModelParameters, positions: np.ndarray, dt: float,
                     hessian: RingHessian | None = None) -> bool:
    """Whether ``I + dt H`` is positive definite at ``positions`` and zero strain (the first
    factorization of a run, :meth:`LinearlyImplicitStepper._factorize`)."""
    hessian = RingHessian(model) if hessian is None else hessian
    band = hessian.banded(np.asarray(positions, dtype=float), model.a2_0, dt)
    try:
        scipy.linalg.cholesky_banded(band, lower=False, check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        return False
    return True


def check_time_step_before_work(system, dt: float, halvings: int = 0) -> None:
    """Refuse, before work, a finite-rate time step ``dt`` that the run cannot make work.

    * any scheme: more than :data:`MAX_STEPS_PER_LOOK` time steps per look (an explicit
      run of very stiff springs: ``model.V1 = 1e8`` gives dt = 1.25e-9, 2e9 steps a look);
    * ``protocol.scheme = "implicit"``: ``I + dt H`` not positive definite at the run's
      start (the stress-free circle plus its noise, zero strain) for ``dt`` and for each
      of its ``halvings`` halvings (the stepper's own remedy), so that the run would fail
      at step 1 (``model.V1 = 3e7``): the message names the largest ``dt / 2^k`` that works.

    Raises
    ------
    ParameterError
        Naming the key to change and the accepted range.
    """
    from mdwrinkle.model.geometry import initial_positions, seeded_noise

    p, model = system.protocol, system.model
    per_look = p.delta / (p.rate * dt)
    if per_look > MAX_STEPS_PER_LOOK:
        largest_delta = MAX_STEPS_PER_LOOK * p.rate * dt
        raise ParameterError(
            f"protocol.delta: got {p.delta!r}, for which each look takes {per_look:.3g} time steps "
            f"of dt = {dt:.4g} (scheme {p.scheme!r}, rate {p.rate:g}); accepted: at most "
            f"{MAX_STEPS_PER_LOOK:.0e} time steps per look: protocol.delta <= {largest_delta:.3g}, "
            f"a larger protocol.rate, or protocol.scheme = 'implicit' (a step set by the growth "
            "rates, not by the stiffest spring)")
    if p.scheme not in ("implicit", "auto"):
        return
    start = initial_positions(model) + seeded_noise(2 * model.N, system.noise.amplitude,
                                                    system.noise.seed, draw=0)
    hessian = RingHessian(model)
    if any(start_factorizes(model, start, dt / 2 ** k, hessian) for k in range(halvings + 1)):
        return
    stable = next((dt / 2 ** k for k in range(halvings + 1, 64)
                   if start_factorizes(model, start, dt / 2 ** k, hessian)), None)
    key = "protocol.dt" if p.dt > 0 else "protocol.dt (0: automatic)"
    accepted = ("no dt down to dt / 2^63 works: softer springs or a smaller noise.amplitude"
                if stable is None else f"protocol.dt <= {stable:.3g} (set it), or softer springs")
    raise ParameterError(
        f"{key}: the implicit step dt = {dt:.4g} (and its {halvings} halvings) cannot be made "
        f"stable for this system: I + dt H is not positive definite at the run's start "
        f"(model.V1 = {model.V1:g}, V2 = {model.V2:g}, V3 = {model.V3:g}, noise.amplitude = "
        f"{system.noise.amplitude:g}), so the run would fail at step 1; accepted: {accepted}")


# ------------------------------------------------------------ the stepper
def _positive(name: str, value, allow_zero: bool = False) -> float:
    value = float(value)
    ok = math.isfinite(value) and (value >= 0 if allow_zero else value > 0)
    if not ok:
        bound = ">= 0" if allow_zero else "> 0"
        raise ParameterError(f"{name}: got {value!r}; accepted: a finite number {bound}")
    return value


class LinearlyImplicitStepper:
    """Finite-rate shrink of Eq. (sim) by linearly implicit Euler steps (module docstring).

    Step ``k -> k + 1`` (strain ``s_k = (rate dt) k``, ``a2_k = a2_0 (1 - s_k)``)::

        (I + dt H(x_k; a2_k)) dx = dt F(x_k; a2_k) + sqrt(2 kT dt) xi_k,   x_{k+1} = x_k + dx

    Parameters
    ----------
    model : ModelParameters
    positions : (2N, 2) array
        State at step ``step`` (copied).
    rate : float
        Strain per unit time, ``>= 0`` (``protocol.rate``; 0 holds the strain).
    dt : float
        Time step, ``> 0``; set by the physics, not by the springs (see
        analysis/BENCHMARK.md for the accuracy against explicit Euler).
    temperature : float
        ``kT``, ``>= 0`` (``noise.temperature``).
    seed : int
        Seed of the ``PCG64`` noise stream.
    step : int
        Steps already taken since strain 0.
    jacobian_every : int
        Refactor ``I + dt H`` every this many steps (1: every step, the
        Rosenbrock-Euler method; larger: a W-method with a lagged Hessian,
        still first order, stable as long as the stiff springs' Hessian
        changes little in between).  At a state where a term of
        ``[model.extra]`` acts (:meth:`~mdwrinkle.model.terms.term.Term.acts_at`: a
        contact, whose Hessian switches on within a step) every step refactors.
    strain_offset : float
        Strain at step 0 (default 0): ``s = strain_offset + (rate dt) step``;
        with ``rate = 0`` it holds the rings at a fixed strain (the growth-rate
        test).
    engine : mdwrinkle.model.engine.Engine, optional
        Where the forces come from (the run's engine); by default the NumPy reference.
    max_displacement : float, optional
        A step that moves a particle by more than this raises
        :class:`~mdwrinkle.errors.RunFailure` (the state is kept), so that the
        caller retries with a smaller ``dt``: a contact term (the excluded
        volume of ``[model.extra]``) must be resolved, not jumped through.

    Raises
    ------
    ParameterError
        Bad ``positions``, ``rate``, ``dt``, ``temperature``, ``step`` or ``jacobian_every``.
    RunFailure
        From :meth:`advance`, if ``I + dt H`` is not positive definite
        (``dt`` times the fastest growth rate reached 1: lower ``dt``) or the
        positions stop being finite.
    """

    def __init__(self, model: ModelParameters, positions: np.ndarray, *, rate: float,
                 dt: float, temperature: float, seed: int, step: int = 0,
                 jacobian_every: int = 1, strain_offset: float = 0.0, engine=None,
                 max_displacement: float | None = None):
        x = np.array(positions, dtype=np.float64)
        if x.shape != (2 * model.N, 2) or not np.all(np.isfinite(x)):
            raise ParameterError(f"positions: got shape {x.shape}; accepted: finite (2N, 2) = "
                                 f"({2 * model.N}, 2) array")
        self.model = model
        if engine is None:
            from mdwrinkle.model.engine import ReferenceEngine

            engine = ReferenceEngine(model)
        self.engine = engine
        self.max_displacement = max_displacement
        self.rate = _positive("protocol.rate", rate, allow_zero=True)
        self.dt = _positive("protocol.dt", dt)
        self.temperature = _positive("noise.temperature", temperature, allow_zero=True)
        if int(step) != step or step < 0:
            raise ParameterError(f"step: got {step!r}; accepted: an integer >= 0")
        if int(jacobian_every) != jacobian_every or jacobian_every < 1:
            raise ParameterError(f"jacobian_every: got {jacobian_every!r}; accepted: an integer >= 1")
        self.seed = int(seed)
        self.strain_offset = float(strain_offset)
        if not (math.isfinite(self.strain_offset) and self.strain_offset < 1.0):
            raise ParameterError(f"strain_offset: got {strain_offset!r}; accepted: a finite number < 1")
        self.jacobian_every = int(jacobian_every)
        self._x = x
        self._step = int(step)
        self._rate_dt = self.rate * self.dt
        self._noise = math.sqrt(2.0 * self.temperature * self.dt)
        self._rng = np.random.Generator(np.random.PCG64(self.seed))
        self._hessian = RingHessian(model)
        self._terms = shared_terms_of(model)
        self._factor = None
        self._factor_step = -1
        self._factor_positions = None
        self._forces = None  # forces at (self._x, step), once computed

    # -------------------------------------------------------------- state
    @property
    def positions(self) -> np.ndarray:
        """Current positions ``(2N, 2)`` (a copy)."""
        return self._x.copy()

    @property
    def step(self) -> int:
        """Steps taken since strain 0."""
        return self._step

    def forces(self) -> np.ndarray:
        """Forces of Eq. (sim) at the current state (do not modify): evaluated once, and
        that evaluation is the right-hand side of the next step."""
        if self._forces is None:
            self._forces = self.engine.forces(self._x, self.a2)
        return self._forces

    @property
    def strain(self) -> float:
        """``s = strain_offset + (rate dt) step`` at the current step."""
        return self._strain_at(self._step)

    def _strain_at(self, step: int) -> float:
        return self.strain_offset + self._rate_dt * step

    @property
    def a2(self) -> float:
        """Inner rest length ``a2_0 (1 - s)`` at the current step."""
        return self.model.a2_0 * (1.0 - self._strain_at(self._step))

    @property
    def bandwidth(self) -> int:
        """Half-bandwidth of the folded ``I + dt H`` (degrees of freedom)."""
        return self._hessian.bandwidth

    def _parameters(self) -> dict:
        return {"dt": self.dt, "rate": self.rate, "temperature": self.temperature,
                "seed": self.seed, "jacobian_every": self.jacobian_every,
                "strain_offset": self.strain_offset}

    def state(self) -> dict:
        """Everything needed to continue bit for bit: NumPy arrays and strings only.

        Keys: ``scheme``, ``positions``, ``step``, ``rng_state`` (JSON of the
        PCG64 state), ``parameters`` (JSON of dt, rate, temperature, seed,
        jacobian_every), and for ``jacobian_every > 1`` the positions and step
        of the last factorization.
        """
        out = {
            "scheme": np.array(SCHEME),
            "positions": self._x.copy(),
            "step": np.array(self._step, dtype=np.int64),
            "rng_state": np.array(json.dumps(self._rng.bit_generator.state)),
            "parameters": np.array(json.dumps(self._parameters(), sort_keys=True)),
        }
        if self._factor_positions is not None:
            out["factor_positions"] = self._factor_positions.copy()
            out["factor_step"] = np.array(self._factor_step, dtype=np.int64)
        return out

    def restore(self, state: dict) -> None:
        """Continue from a :meth:`state` of a stepper with the same model and parameters.

        Raises
        ------
        ParameterError
            If the state is of another scheme or other ``dt``, ``rate``,
            ``temperature``, ``seed`` or ``jacobian_every``.
        """
        scheme = str(state["scheme"])
        if scheme != SCHEME:
            raise ParameterError(f"state.scheme: got {scheme!r}; accepted: {SCHEME!r}")
        saved = json.loads(str(state["parameters"]))
        for key, value in self._parameters().items():
            if saved.get(key) != value:
                raise ParameterError(f"protocol.{key}: the state has {saved.get(key)!r}, "
                                     f"this stepper {value!r}; accepted: the same value")
        x = np.array(state["positions"], dtype=np.float64)
        if x.shape != self._x.shape:
            raise ParameterError(f"state.positions: got shape {x.shape}; accepted: {self._x.shape}")
        self._x = x
        self._step, self._forces = int(state["step"]), None
        self._rng.bit_generator.state = json.loads(str(state["rng_state"]))
        self._factor, self._factor_positions, self._factor_step = None, None, -1
        if "factor_positions" in state:
            self._factorize(np.array(state["factor_positions"], dtype=np.float64),
                            int(state["factor_step"]))

    # -------------------------------------------------------------- stepping
    def _factorize(self, x: np.ndarray, step: int) -> None:
        a2 = self.model.a2_0 * (1.0 - self._strain_at(step))
        band = self._hessian.banded(x, a2, self.dt, trim=True)
        try:
            self._factor = scipy.linalg.cholesky_banded(band, lower=False, check_finite=False)
        except np.linalg.LinAlgError:
            raise RunFailure(
                f"protocol.dt: I + dt H is not positive definite at strain "
                f"{self._strain_at(step):.6g} (dt = {self.dt!r} times the fastest growth rate "
                f"reached 1); accepted: a smaller dt") from None
        self._factor_step = step
        self._factor_positions = x.copy() if self.jacobian_every > 1 else None

    def advance(self, n_steps: int) -> None:
        """Take ``n_steps`` steps of size ``dt``."""
        if int(n_steps) != n_steps or n_steps < 0:
            raise ParameterError(f"n_steps: got {n_steps!r}; accepted: an integer >= 0")
        model, order = self.model, self._hessian.order
        shape = self._x.shape
        with one_blas_thread():
            self._advance(int(n_steps), model, order, shape)

    def _advance(self, n_steps: int, model: ModelParameters, order: np.ndarray, shape) -> None:
        for _ in range(n_steps):
            stop_flag.check()  # a signal leaves between two whole steps (mdwrinkle.util.stop_flag)
            x, k = self._x, self._step
            if (self._factor is None or k - self._factor_step >= self.jacobian_every
                    or any(term.acts_at(x) for term in self._terms)):
                self._factorize(x, k)
            rhs = self.dt * self.forces()
            rhs += self._noise * self._rng.standard_normal(shape)
            folded = scipy.linalg.cho_solve_banded((self._factor, False), rhs.reshape(-1)[order],
                                                   check_finite=False)
            dx = np.empty(self._x.size)
            dx[order] = folded
            dx = dx.reshape(shape)
            if self.max_displacement is not None:
                largest = float(np.sqrt(np.max(np.einsum("ij,ij->i", dx, dx))))
                if not largest <= self.max_displacement:
                    raise RunFailure(f"protocol.dt: a step at strain {self._strain_at(k):.6g} moves "
                                     f"a particle by {largest:.3g} > {self.max_displacement:.3g} "
                                     f"(dt = {self.dt!r}); accepted: a smaller dt")
            self._x = x + dx
            self._step, self._forces = k + 1, None
            if not np.all(np.isfinite(self._x)):
                raise RunFailure(f"positions: not finite after step {self._step}; "
                                 f"accepted: a smaller protocol.dt")


class ExplicitEulerStepper(LinearlyImplicitStepper):
    """The reference trajectory: explicit Euler ``x += dt F + sqrt(2 kT dt) xi`` in NumPy.

    Same interface, noise stream and strain schedule as
    :class:`LinearlyImplicitStepper` (the same seed draws the same ``xi_k``),
    so the two schemes can be compared step for step; stable for
    ``dt < 2 / lambda_max`` only.  The OpenMM ``CustomIntegrator`` of the
    run is the fast form of the same scheme.
    """

    def _parameters(self) -> dict:
        return {**super()._parameters(), "scheme": "explicit_euler"}

    def advance(self, n_steps: int) -> None:
        """Take ``n_steps`` explicit Euler steps of size ``dt``."""
        if int(n_steps) != n_steps or n_steps < 0:
            raise ParameterError(f"n_steps: got {n_steps!r}; accepted: an integer >= 0")
        shape = self._x.shape
        for _ in range(int(n_steps)):
            stop_flag.check()
            x = self._x + self.dt * self.forces()
            self._x = x + self._noise * self._rng.standard_normal(shape)
            self._step, self._forces = self._step + 1, None
        if not np.all(np.isfinite(self._x)):
            raise RunFailure(f"positions: not finite after step {self._step}; "
                             f"accepted: protocol.dt < 2 / lambda_max")

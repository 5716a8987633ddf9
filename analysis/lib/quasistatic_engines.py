"""Whole quasi-static runs, step by step, on several engines from the same starting states.

The system: the bond-normal finite-mode reading of Eq. (sim) of
``tests/test_run.py::ONSET_SYSTEMS["finite_mode"]`` (N = 200, R0 = 15,
a3 = 0.3, V = 50, 50, 30, J = 0.1, bond normals: linear onset s_c = 0.119,
n_c = 44), other N with R0 = 15 N / 200 (same spacing, so the same a2_0,
tolerance and onset strain, n_c scaling with N).  The schedule is the run's
(:class:`mdwrinkle.runner.shrink_run.ShrinkRun`): the initial noise (RMS 1e-6, draw 0 of
seed 0) relaxed at s = 0, history forgotten, then steps of ``DELTA`` with a
kick (RMS 3e-4, ``seeded_noise(..., seed, draw=step)``) every ``KICK_EVERY``
steps, to ``MAX_STRAIN``.

:func:`record_path` runs that schedule with one relaxer and keeps, for
every step, the state it started from (``current``, ``previous``), the kick
and a category:

* ``circle``: no kick, before the first generation: the breathing guess;
* ``kick``: a kicked step before the first generation;
* ``post-onset``: every step past the linear onset s_c
  (:func:`mdwrinkle.theory.stability.linear_onset`), kicked or not.  (The run's
  event detector is not used for this: in this system the first unstable
  step collapses the rings into a multiply wound coil, nearly circular about
  its centre, that neither the spectral onset nor the local crossing test
  sees.)

:func:`replay` then relaxes chosen steps with any engine from exactly those
states, timing each and checking the result with the reference forces
(:func:`mdwrinkle.model.reference.forces`).  Engines: the mdwrinkle relaxer
(``QuasiStaticRelaxer``, ``minimizer = "lbfgs"`` or ``"newton"``) and LAMMPS's
conjugate gradients (:class:`LammpsCG`, optional).
"""

from __future__ import annotations

import time
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.lib.lammps import load_lammps, write_data_file
from mdwrinkle.model import reference
from mdwrinkle.errors import RunFailure
from mdwrinkle.detect.events import EventDetector, chains_cross
from mdwrinkle.model.geometry import initial_positions, seeded_noise
from mdwrinkle.config.schema import ModelParameters, SystemParameters
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer, starting_guesses
from mdwrinkle.theory.stability import linear_onset
from mdwrinkle.protocols.quasistatic.stepper import automatic_tolerance

#: tests/test_run.py::ONSET_SYSTEMS["finite_mode"] at N = 200.
MODEL = dict(N=200, R0=15.0, J=0.1, V1=50.0, V2=50.0, V3=30.0, bending="bond")
#: The run's schedule (tests/test_run.py's onset test: delta = 5e-4, kicks every 1e-3 of strain).
DELTA = 5e-4
KICK_EVERY = 2
KICK_AMPLITUDE = 3e-4
NOISE = 1e-6
SEED = 0
MAX_STRAIN = 0.135
#: Failure limit of a step, in tolerances (the run's max_residual_factor).
MAX_RESIDUAL_FACTOR = 10.0
#: Restarts of LAMMPS's minimizer while the reference residual is above the tolerance.
LAMMPS_RESTARTS = 3


def model_for(n: int = 200) -> ModelParameters:
    """The finite-mode model with ``n`` particles per chain and ``R0 = 15 n / 200``."""
    return ModelParameters(**{**MODEL, "N": n, "R0": MODEL["R0"] * n / 200})


def tolerance_for(model: ModelParameters) -> float:
    """The run's automatic tolerance (RMS force per particle) for this model."""
    return automatic_tolerance(SystemParameters(model=model))


def rms_force(model: ModelParameters, positions: np.ndarray, a2: float) -> float:
    """RMS force per particle from the reference forces of Eq. (sim)."""
    return reference.rms_force(reference.forces(positions, model, a2))


@dataclass
class StepStart:
    """Where one step of the schedule starts."""

    step: int
    strain: float
    current: np.ndarray
    previous: np.ndarray
    kick: np.ndarray | None
    category: str


def kick_at(model: ModelParameters, step: int) -> np.ndarray | None:
    """The run's kick of step ``step`` (None between kicks)."""
    if step % KICK_EVERY:
        return None
    return seeded_noise(2 * model.N, KICK_AMPLITUDE, SEED, draw=step)


def record_path(model: ModelParameters, minimizer: str = "newton", max_strain: float = MAX_STRAIN,
                platform: str = "Reference") -> dict:
    """Run the schedule with one relaxer; every step's start, category, time and residual.

    Returns
    -------
    dict
        ``starts`` (list of :class:`StepStart`), ``seconds`` (per step, the
        relaxation only), ``settle_s``, ``onset`` (s_c), ``first_generation``
        (strain, mode of the run's detector, or None), ``crossed`` (first
        strain where the chains cross, or None), ``worst_rms`` (reference
        forces, over the steps), ``minimizer_calls``, ``newton_iterations``
        and ``energies`` (of the relaxed state, per step).
    """
    tol = tolerance_for(model)
    start = initial_positions(model) + seeded_noise(2 * model.N, NOISE, SEED, draw=0)
    relaxer = QuasiStaticRelaxer(model, start, model.a2_0, tol, MAX_RESIDUAL_FACTOR * tol,
                                 platform=platform, minimizer=minimizer)
    began = time.perf_counter()
    relaxer.relax(model.a2_0)
    relaxer.forget_history()
    settle = time.perf_counter() - began
    detector = EventDetector(SystemParameters(model=model))
    s_c = linear_onset(model, max_strain=0.5).onset_strain
    starts, seconds, worst, onset, crossed, calls, iterations, energies = [], [], 0.0, None, None, [], [], []
    steps = int(round(max_strain / DELTA))
    for k in range(1, steps + 1):
        strain, kick = k * DELTA, kick_at(model, k)
        category = "post-onset" if strain > s_c else ("kick" if kick is not None else "circle")
        starts.append(StepStart(k, strain, relaxer.current, relaxer.previous, kick, category))
        began = time.perf_counter()
        report = relaxer.relax(model.a2_at(strain), kick)
        seconds.append(time.perf_counter() - began)
        calls.append(report.minimizer_calls)
        iterations.append(report.newton_iterations)
        energies.append(reference.energy(relaxer.current, model, relaxer.a2))
        worst = max(worst, rms_force(model, relaxer.current, relaxer.a2))
        fired = detector.detect(relaxer.current, strain, k, relaxer.a2)
        if "first_generation" in fired:
            event = detector.events["first_generation"]
            onset = (event["strain"], event["mode"])
        if crossed is None and chains_cross(relaxer.current):
            crossed = strain
    return {"starts": starts, "seconds": seconds, "settle_s": settle, "onset": s_c,
            "first_generation": onset, "crossed": crossed, "worst_rms": worst,
            "minimizer_calls": calls, "newton_iterations": iterations, "energies": energies}


class LammpsCG:
    """LAMMPS ``minimize`` with ``min_style cg`` on the rings, one MPI rank.

    ``bond_style harmonic`` (``K (r - r0)^2``: K = V), ``angle_style cosine``
    (``K (1 + cos theta)`` = ``-J n_{i+1}.n_i + J`` for bond normals: K = J),
    the inner rest length set per step by ``bond_coeff 2 V2 a2``.  LAMMPS's
    ``ftol`` is the 2-norm of the global force vector (``min_modify norm
    two``), ``sqrt(2N)`` times the RMS force per particle: it is asked for
    ``sqrt(2N) tolerance`` with ``etol = 0``, and the residual reached is
    checked with the reference forces; ``minimize`` is rerun (a fresh CG) up
    to :data:`LAMMPS_RESTARTS` times while it is above the tolerance.
    """

    def __init__(self, model: ModelParameters, positions: np.ndarray, tolerance: float):
        lammps = load_lammps()
        self.model, self.tolerance = model, float(tolerance)
        self.lmp = lammps(cmdargs=["-log", "none", "-screen", "none", "-nocite"])
        with tempfile.TemporaryDirectory() as folder:
            data = Path(folder) / "rings.data"
            write_data_file(model, np.asarray(positions, dtype=float), data)
            self.lmp.commands_list([
                "units lj", "dimension 2", "atom_style angle", "boundary p p p",
                "atom_modify map array sort 0 0.0", f"read_data {data}",
                "bond_style harmonic", f"bond_coeff 1 {model.V1!r} {model.a1!r}",
                f"bond_coeff 2 {model.V2!r} {model.a2_0!r}", f"bond_coeff 3 {model.V3!r} {model.a3!r}",
                "angle_style cosine", f"angle_coeff 1 {model.J!r}",
                "special_bonds lj 0.0 0.0 0.0", "comm_modify cutoff 4.0",
                "neighbor 0.5 bin", "neigh_modify every 1 delay 0 check yes",
                "fix plane all enforce2d", "thermo 0",
                "min_style cg", "min_modify norm two",
            ])
        self._ftol = float(np.sqrt(2 * model.N)) * self.tolerance

    def set_positions(self, positions: np.ndarray) -> None:
        x = np.zeros((2 * self.model.N, 3))
        x[:, :2] = positions
        self.lmp.scatter_atoms("x", 1, 3, np.ctypeslib.as_ctypes(x.reshape(-1)))

    def positions(self) -> np.ndarray:
        values = self.lmp.gather_atoms("x", 1, 3)
        return np.ctypeslib.as_array(values).reshape(-1, 3)[:, :2].copy()

    def relax(self, start: np.ndarray, a2: float) -> tuple[np.ndarray, float, int]:
        """Set a2, minimize from ``start``; ``(positions, reference RMS force, minimize calls)``."""
        self.lmp.command(f"bond_coeff 2 {self.model.V2!r} {float(a2)!r}")
        self.set_positions(start)
        calls = 0
        while True:
            self.lmp.command(f"minimize 0.0 {self._ftol!r} 1000000 10000000")
            calls += 1
            x = self.positions()
            rms = rms_force(self.model, x, a2)
            if rms <= self.tolerance or calls > LAMMPS_RESTARTS or not np.isfinite(rms):
                return x, rms, calls

    def close(self) -> None:
        self.lmp.close()


def _lammps_with_guesses(lmp: LammpsCG, model: ModelParameters, s: StepStart, a2: float,
                         tol: float) -> tuple[np.ndarray, float, int]:
    """One step of LAMMPS CG with mdwrinkle's guesses (see :func:`replay`)."""
    guesses = starting_guesses(model, s.current, s.previous, model.a2_at(s.strain - DELTA), a2)
    if s.kick is None:
        for guess in guesses:
            rms = rms_force(model, guess, a2)
            if rms <= tol:
                return guess, rms, 0
        return lmp.relax(guesses[-1], a2)
    return lmp.relax(guesses[-1] + s.kick, a2)


def replay(engine: str, model: ModelParameters, starts: list[StepStart],
           platform: str = "Reference") -> list[dict]:
    """Relax each of ``starts`` with ``engine`` from its recorded state; time and check each.

    ``engine``: ``"newton"`` or ``"lbfgs"`` (:class:`QuasiStaticRelaxer`
    restored to the step's ``current`` / ``previous``: it uses its own
    guesses; ``"lbfgs-CPU"``: on OpenMM's CPU platform) or ``"lammps-cg"``
    (:class:`LammpsCG` from ``current`` plus the kick, LAMMPS's own loop) or
    ``"lammps-cg-guess"`` (LAMMPS with mdwrinkle's guess policy, to separate
    the engine from the policy: without a kick the first converged of the
    breathing and extrapolated guesses is accepted with no ``minimize``,
    otherwise ``minimize`` starts from the extrapolated guess, plus the kick).
    Returns one row per step: ``step``, ``category``, ``seconds``, ``rms``
    (reference forces), ``energy`` (Eq. (sim), reference), ``calls`` and the
    failure message, if any.
    """
    tol = tolerance_for(model)
    rows = []
    if engine in ("lammps-cg", "lammps-cg-guess"):
        lmp = LammpsCG(model, starts[0].current, tol)
        try:
            for s in starts:
                a2 = model.a2_at(s.strain)
                began = time.perf_counter()
                if engine == "lammps-cg":
                    x, rms, calls = lmp.relax(s.current if s.kick is None else s.current + s.kick, a2)
                else:
                    x, rms, calls = _lammps_with_guesses(lmp, model, s, a2, tol)
                rows.append({"step": s.step, "category": s.category,
                             "seconds": time.perf_counter() - began, "rms": rms, "calls": calls,
                             "energy": reference.energy(x, model, model.a2_at(s.strain)),
                             "error": "" if rms <= MAX_RESIDUAL_FACTOR * tol else "above the limit"})
        finally:
            lmp.close()
        return rows
    minimizer, _, named_platform = engine.partition("-")
    relaxer = QuasiStaticRelaxer(model, starts[0].current, model.a2_at(starts[0].strain - DELTA), tol,
                                 MAX_RESIDUAL_FACTOR * tol, platform=named_platform or platform,
                                 minimizer=minimizer)
    for s in starts:
        relaxer.restore({"current": s.current, "previous": s.previous,
                         "a2": model.a2_at(s.strain - DELTA)})
        began = time.perf_counter()
        try:
            report = relaxer.relax(model.a2_at(s.strain), s.kick)
            error, calls = "", report.minimizer_calls
        except RunFailure as failure:
            error, calls = str(failure)[:100], -1
        seconds = time.perf_counter() - began
        a2 = model.a2_at(s.strain)
        rows.append({"step": s.step, "category": s.category, "seconds": seconds,
                     "rms": rms_force(model, relaxer.current, a2) if not error else float("nan"),
                     "energy": reference.energy(relaxer.current, model, a2) if not error else float("nan"),
                     "calls": calls, "error": error})
    return rows

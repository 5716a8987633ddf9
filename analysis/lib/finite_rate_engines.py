"""Finite-rate engines behind one small interface, and the event loop that runs them.

Every engine integrates the overdamped flow of Eq. (sim) while a2 shrinks,
``x_{k+1} = x_k + dt F(x_k; a2_0 (1 - rate dt k)) + noise``, and offers
``advance(n_steps)``, ``positions`` ((2N, 2), outer chain first), ``step``
and ``strain``:

* ``implicit``: :class:`mdwrinkle.protocols.finite_rate.integrators.LinearlyImplicitStepper`;
* ``explicit``: :class:`mdwrinkle.protocols.finite_rate.integrators.ExplicitEulerStepper` (NumPy);
* ``openmm-explicit``: the run's ``CustomIntegrator``
  (:func:`mdwrinkle.protocols.finite_rate.explicit_stepper.overdamped_integrator`) on an
  :class:`mdwrinkle.model.openmm_system.OpenMMRings` context, any platform;
* ``lammps``: LAMMPS ``fix brownian`` (``gamma_t 1``, Gaussian noise,
  ``x += dt F + sqrt(2 kT dt) xi``), ``bond_style harmonic`` (``K (r - r0)^2``:
  K = V), ``angle_style cosine`` (``K (1 + cos theta)`` = ``-J n_{i+1}.n_i + J``
  for bond normals: K = J), the inner rest length set every step by
  ``fix adapt ... bond harmonic r0`` from ``a2_0 (1 - rate dt step)``.
  Optional (``pip install lammps mpich``);
  :func:`analysis.lib.lammps.lammps_available` says why not.

:func:`run_events` reads the run's events (:class:`mdwrinkle.detect.events.EventDetector`)
every ``CHECK_STRAIN`` of strain.
"""

from __future__ import annotations

from dataclasses import asdict
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.lib.lammps import load_lammps, write_data_file
from mdwrinkle.errors import RunFailure
from mdwrinkle.detect.events import EventDetector
from mdwrinkle.model.geometry import initial_positions, seeded_noise, split_chains
from mdwrinkle.protocols.finite_rate.integrators import ExplicitEulerStepper, LinearlyImplicitStepper
from mdwrinkle.config.schema import ModelParameters, SystemParameters
from mdwrinkle.detect.spectra import dominant_mode

#: The finite-mode system of the finite-rate benchmarks (N = 200); other N scale R0 with N (same spacing).
MODEL = dict(N=200, R0=15.0, a3=0.3, V1=50.0, V2=2.0, V3=1.0, J=0.01, bending="bond")
RATE = 2e-4
TEMPERATURE = 1.6667e-16
AMPLITUDE = 1e-6
#: Strain between event checks.
CHECK_STRAIN = 2e-4
#: Give up here if no second generation came.
MAX_STRAIN = 0.22
#: Long-wave takeover: the dominant mode is at most this fraction of the first generation's.
LONG_WAVE = 0.25


def model_for(n: int = 200) -> ModelParameters:
    """The finite-mode model with ``n`` particles per chain and ``R0 = 15 n / 200``."""
    return ModelParameters(**{**MODEL, "N": n, "R0": MODEL["R0"] * n / 200})


def start(model: ModelParameters, seed: int) -> np.ndarray:
    """The stress-free rings plus the run's seeded initial noise (draw 0)."""
    return initial_positions(model) + seeded_noise(2 * model.N, AMPLITUDE, seed, draw=0)


class OpenMMExplicit:
    """The run's explicit Euler inside OpenMM; OpenMM's RNG, seeded ``seed + 1`` as the run does."""

    def __init__(self, model, positions, *, rate, dt, temperature, seed, platform="Reference"):
        import openmm

        from mdwrinkle.model.openmm_system import OpenMMRings
        from mdwrinkle.protocols.finite_rate.explicit_stepper import overdamped_integrator

        self.integrator = overdamped_integrator(model, dt, rate, temperature, seed + 1)
        self.rings = OpenMMRings(model, positions, a2=model.a2_0, platform=platform,
                                 integrator=self.integrator)
        self.integrator.setPerDofVariableByName("plane", [openmm.Vec3(1.0, 1.0, 0.0)] * (2 * model.N))
        self.rate_dt, self.step = rate * dt, 0

    def advance(self, n_steps: int) -> None:
        self.integrator.step(int(n_steps))
        self.step += int(n_steps)

    @property
    def strain(self) -> float:
        return self.rate_dt * self.step

    @property
    def positions(self) -> np.ndarray:
        x = self.rings.positions()
        if not np.all(np.isfinite(x)):
            raise RunFailure(f"positions: not finite after step {self.step}")
        return x


class LammpsBrownian:
    """LAMMPS ``fix brownian`` on the rings (module docstring), one MPI rank, one thread."""

    def __init__(self, model, positions, *, rate, dt, temperature, seed):
        lammps = load_lammps()
        self.model, self.rate_dt, self.step = model, rate * dt, 0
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
                "neighbor 0.5 bin", "neigh_modify every 10 delay 0 check yes",
                f"timestep {dt!r}",
                f"variable a2 equal {model.a2_0!r}*(1.0-{self.rate_dt!r}*step)",
                # LAMMPS wants T > 0: no noise is "rng none"
                f"fix move all brownian {float(temperature) if temperature > 0 else 1.0!r} "
                f"{int(seed) + 1} gamma_t 1.0 rng {'gaussian' if temperature > 0 else 'none'}",
                "fix shrink all adapt 1 bond harmonic r0 2 v_a2 reset no",
                "fix plane all enforce2d", "thermo 0", "run 0 post no",
            ])

    def advance(self, n_steps: int) -> None:
        self.lmp.command(f"run {int(n_steps)} pre no post no")
        self.step += int(n_steps)

    @property
    def strain(self) -> float:
        return self.rate_dt * self.step

    def _gather(self, name: str) -> np.ndarray:
        values = self.lmp.gather_atoms(name, 1, 3)
        return np.ctypeslib.as_array(values).reshape(-1, 3)[:, :2].copy()

    @property
    def positions(self) -> np.ndarray:
        x = self._gather("x")
        if not np.all(np.isfinite(x)):
            raise RunFailure(f"positions: not finite after step {self.step}")
        return x

    def forces(self) -> np.ndarray:
        """Forces of the last evaluation (at :attr:`positions`)."""
        return self._gather("f")

    def close(self) -> None:
        self.lmp.close()


ENGINES = {"implicit": LinearlyImplicitStepper, "explicit": ExplicitEulerStepper,
           "openmm-explicit": OpenMMExplicit, "lammps": LammpsBrownian}


def make_engine(name: str, model: ModelParameters, seed: int, dt: float, **options):
    """Engine ``name`` at the stress-free start plus the seeded initial noise."""
    return ENGINES[name](model, start(model, seed), rate=RATE, dt=dt, temperature=TEMPERATURE,
                         seed=seed, **options)


def run_events(engine, model: ModelParameters, *, stop_after: str = "second",
               max_strain: float = MAX_STRAIN) -> dict:
    """Advance ``engine`` to the second generation (or the first), reading events every CHECK_STRAIN.

    The events are the run's own (:class:`mdwrinkle.detect.events.EventDetector`,
    default ``[events]``: threshold 0.01 a3, the first generation's band
    followed within 15 %, a second generation at n <= 0.8 n1 above the
    band's peak; breakdown = chains crossing).  Also recorded, and waited
    for: the *long-wave takeover*, the first state whose dominant outer mode
    (over all n >= 2) is at most ``LONG_WAVE * n1`` (the n = 2-5 pattern the
    finite-mode system shows; a robust reading of the second generation that a peak drifting
    or hopping inside the first band, e.g. 95 -> 71, cannot trigger).  The
    *end of the first generation* (``end_strain``, ``end_mode``,
    ``end_kind``) is the earlier of the long-wave takeover and the breakdown
    (chains crossing; ``breakdown_mode``: the dominant mode then).  Returns strains and modes of
    both generations (None when not reached), the steps taken, the wall
    time (event checks included: the same for every engine) and the
    failure message, if any.
    """
    detector = EventDetector(SystemParameters().replace(model=asdict(model)))
    per_check = max(1, round(CHECK_STRAIN / (RATE * engine_dt(engine))))
    row = {"first_strain": None, "first_mode": None, "second_strain": None, "second_mode": None,
           "long_wave_strain": None, "long_wave_mode": None, "breakdown_strain": None,
           "breakdown_mode": None, "failure": None}
    began = time.perf_counter()
    try:
        while engine.strain < max_strain:
            engine.advance(per_check)
            positions = engine.positions
            fired = detector.detect(positions, engine.strain, engine.step,
                                    model.a2_at(engine.strain))
            peak, _ = dominant_mode(split_chains(positions)[0])
            if row["first_mode"] is not None and row["long_wave_strain"] is None:
                if peak.mode <= LONG_WAVE * row["first_mode"]:
                    row.update(long_wave_strain=engine.strain, long_wave_mode=peak.mode)
            if "breakdown" in fired:
                row["breakdown_mode"] = peak.mode
            for name in fired:
                event = detector.events[name]
                key = {"first_generation": "first", "second_generation": "second",
                       "breakdown": "breakdown"}[name]
                row[f"{key}_strain"] = event["strain"]
                if "mode" in event:
                    row[f"{key}_mode"] = event["mode"]
            if ("first_generation" in fired and stop_after == "first") or \
                    (row["long_wave_strain"] is not None and "second_generation" in detector.events) \
                    or "breakdown" in detector.events:
                break
    except RunFailure as error:
        row["failure"] = str(error)
    ends = [(row[f"{k}_strain"], row[f"{k}_mode"], k) for k in ("long_wave", "breakdown")
            if row[f"{k}_strain"] is not None]
    end = min(ends) if ends else (None, None, None)
    row.update(end_strain=end[0], end_mode=end[1], end_kind=end[2])
    row.update(steps=engine.step, wall_s=time.perf_counter() - began)
    return row


def engine_dt(engine) -> float:
    """The engine's time step (from its strain per step)."""
    rate_dt = getattr(engine, "rate_dt", None)
    return (rate_dt / RATE) if rate_dt is not None else engine.dt

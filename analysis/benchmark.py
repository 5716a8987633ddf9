"""Benchmark: the quasi-static step against NumPy/SciPy loops (issue 6), the finite-rate shrink against LAMMPS (issue 12).

Only public names of the package are used (no private attributes, no
monkey-patching); the hand-written SciPy loop is ``analysis/scipy_baseline.py``
and the finite-rate engines are ``analysis/finite_rate_engines.py``.

Quasi-static part.  What is timed.  Shrink steps ``a2 -> a2 - delta a2_0`` of the Fig. 5 model
(``ModelParameters()``: R0 = 15, a3 = 0.3, J = 0.5, V = 50, 2, 30, bending
"neighbor") with N particles per chain, in the regime that matters:

* start: the closed-form circular equilibrium at strain ``s``
  (:func:`mdwrinkle.theory.stability.circular_equilibrium`) plus one seeded kick of
  RMS ``noise.kick_amplitude`` (the run's symmetry-breaking kick), relaxed by
  each method itself (timed: the "kick" table), then the history is forgotten,
  as the run does after relaxing its initial noise;
* ``s = 0.02`` (far below the onset) and ``s = 0.07`` (close to it; the linear
  onset of this model is s_c = 0.078 in the zigzag mode N/2 for every N here),
  consecutive steps of ``delta = 1e-5`` and ``1e-4``, ending at least 0.003
  below s_c.

Every method has the same convergence rule, RMS force per particle at most
the tolerance (one value for all N, stated in the output), and after every
step the accepted state is checked with the NumPy reference forces
(:func:`mdwrinkle.model.reference.forces`, untimed): the table shows the worst RMS
and max force over the steps.  Methods:

* ``openmm-<platform>``: :class:`mdwrinkle.protocols.quasistatic.relaxation.QuasiStaticRelaxer` on
  Reference and CPU (CUDA, OpenCL, HIP, Metal when installed with a device;
  skipped otherwise);
* ``scipy-lbfgs`` / ``scipy-cg``: :class:`scipy_baseline.BaselineRelaxer` (analysis/scipy_baseline.py),
  ``scipy.optimize.minimize`` with L-BFGS-B / CG on the vectorized NumPy energy
  and forces, started from the extrapolated guess ``2 x_k - x_{k-1}`` (the
  loop a user writes by hand; it was mdwrinkle's own guess policy before);
* ``scipy-lbfgs-breathing``: the same with mdwrinkle's present guess policy,
  to separate the engine from the policy;
* ``reference-cg``: the paper's Polak-Ribiere CG of :mod:`mdwrinkle.model.reference`
  (N = 200 only: it is slow).

Each case is repeated (``--repeats``; the start state is restored, so every
repeat does the same work) and the median is reported with the range.  Force
evaluations per step are exact for the NumPy methods (their public
``evaluations`` counter); the OpenMM relaxer exposes no such counter, so its
column reads n/a (the earlier replay patched private methods).  Also measured: where the OpenMM loop's time goes (cProfile),
its resident memory over a long loop, the Reference/CPU crossover and the
lowest RMS force OpenMM's L-BFGS reaches (``--floor``).

BLAS is limited to one thread (set below, before NumPy loads): SciPy's
L-BFGS-B calls BLAS on tiny matrices, and on this 2-core machine shared with
other jobs a multi-threaded OpenBLAS made each of its iterations ~20x slower.

Finite-rate part (:func:`finite_rate`).  Issue 9's finite-mode system
(R0 = 15 N / 200, a3 = 0.3, V = 50, 2, 1, J = 0.01, bond normals, rate 2e-4,
kT = 1.6667e-16) on every engine of ``finite_rate_engines``: the run's
explicit OpenMM ``CustomIntegrator`` (Reference, CPU), LAMMPS ``fix
brownian`` (when ``pip install lammps mpich`` is done; skipped with the
reason otherwise) at dt = 0.003, and the linearly implicit stepper at its
automatic dt (:func:`mdwrinkle.protocols.finite_rate.integrators.automatic_time_step`).  Full mode:
whole runs at N = 200 from the circle to the end of the first generation
(events and wall time, 4 seeds), and timed windows at N = 200, 2000, 20000
extrapolated to the same strain.  Quick mode: the N = 200 windows only.

Whole quasi-static runs (:func:`whole_run`, issue 12 item 2).  The
finite-mode bond-normal system of ``tests/test_run.py::ONSET_SYSTEMS`` at
N = 200, 2000, 20000 (R0 = 15 N / 200), the run's schedule (delta = 5e-4, a
kick every 2 steps) run once by the Newton relaxer; its circle, kick and
post-onset steps are replayed from the same states by the Newton and L-BFGS
relaxers and by LAMMPS ``minimize`` (``min_style cg``, ftol = sqrt(2N) times
the RMS tolerance; plain, and with mdwrinkle's guesses), each result checked
with the reference forces (``analysis/quasistatic_engines.py``).  Whole-run
steps/s = steps / sum over categories of (steps x mean replayed time).

Usage::

    .venv/bin/python analysis/benchmark.py --quick      # CI: N = 200, 600, few steps (< 1.5 min)
    .venv/bin/python analysis/benchmark.py --whole-run-only   # quasi-static whole runs vs LAMMPS CG (~3 min)
    .venv/bin/python analysis/benchmark.py              # N = 200, 600, 2000, 10^4 (~15 min)
    .venv/bin/python analysis/benchmark.py --finite-only   # the finite-rate part only (~4 min)
    .venv/bin/python analysis/benchmark.py --goals   # issue 18's goals, whole processes (analysis/goals.py, ~3 min)

Writes ``<out>/benchmark.md`` (the tables) and ``<out>/benchmark.json`` (the
raw numbers); ``--out`` defaults to analysis/output.  Timings are wall clock
on whatever else the machine runs (its load average is recorded).
"""

from __future__ import annotations

import os

for _variable in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_variable, "1")

import argparse  # noqa: E402
import cProfile  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform as _platform  # noqa: E402
import pstats  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Callable  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
for _path in (ROOT, ROOT / "analysis"):
    if str(_path) not in sys.path:
        sys.path.insert(0, str(_path))

import openmm  # noqa: E402
import scipy  # noqa: E402

from mdwrinkle.model import reference  # noqa: E402
from mdwrinkle.model.geometry import ring, seeded_noise  # noqa: E402
from mdwrinkle.protocols.finite_rate.integrators import automatic_time_step  # noqa: E402
from mdwrinkle.model.openmm_system import OpenMMRings, available_platforms  # noqa: E402
from mdwrinkle.config.schema import ModelParameters, NoiseParameters, ProtocolParameters, SystemParameters  # noqa: E402
from mdwrinkle.protocols.quasistatic.stepper import automatic_tolerance  # noqa: E402
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer  # noqa: E402
from mdwrinkle.theory.stability import circular_equilibrium, linear_onset  # noqa: E402

import finite_rate_engines as finite  # noqa: E402  (analysis/)
import quasistatic_engines as qs_engines  # noqa: E402  (analysis/)
from scipy_baseline import BaselineRelaxer  # noqa: E402  (analysis/)

OUTPUT = ROOT / "analysis" / "output"

#: Accelerator platforms tried when installed.
GPU_PLATFORMS = ("CUDA", "OpenCL", "HIP", "Metal")

#: Strains of the two regimes.
REGIMES = {"far": 0.02, "near": 0.07}

#: Shrink steps (relative to a2_0).
DELTAS = (1e-5, 1e-4)

#: Steps end at least this far below the linear onset s_c.
ONSET_MARGIN = 0.003

#: Seed of the benchmark's kicks.
SEED = 7

#: The method whose steps per second the others are compared with.
BASELINE = "scipy-lbfgs"


@dataclass(frozen=True)
class Settings:
    """What one benchmark run measures.

    Attributes
    ----------
    sizes : tuple of int
        N per chain.
    steps : dict
        Shrink steps timed per case, by N.
    repeats : int
        Repetitions of each case (medians are reported).
    memory_steps : int
        Steps of the memory loop (N = 200).
    profile_sizes : tuple of int
        N at which the OpenMM loop is profiled.
    floor : bool
        Measure the lowest RMS force OpenMM's L-BFGS reaches.
    kick_repeat_limit : float
        A kick relaxation is repeated (for the median) only if the first took
        less than this (s).
    """

    sizes: tuple[int, ...]
    steps: dict[int, int]
    repeats: int
    memory_steps: int
    profile_sizes: tuple[int, ...]
    floor: bool
    kick_repeat_limit: float


QUICK = Settings(sizes=(200, 600), steps={200: 10, 600: 6}, repeats=2, memory_steps=2000,
                 profile_sizes=(200,), floor=False, kick_repeat_limit=0.1)
FULL = Settings(sizes=(200, 600, 2000, 10_000), steps={200: 200, 600: 100, 2000: 30, 10_000: 10},
                repeats=3, memory_steps=100_000, profile_sizes=(200, 10_000), floor=True,
                kick_repeat_limit=1.0)


# ------------------------------------------------------------------ the model
def model_for(n: int) -> ModelParameters:
    """The Fig. 5 model with ``n`` particles per chain."""
    return dataclasses.replace(ModelParameters(), N=n)


def benchmark_tolerance() -> float:
    """The run's automatic tolerance for the Fig. 5 system (N = 200), used for every N.

    ``automatic_tolerance`` scales with ``a2_0 ~ 1/N``; at N >= 2000 it falls
    below what L-BFGS reaches (see the floor table), so one absolute value
    is used for all sizes.
    """
    return automatic_tolerance(SystemParameters())


def circle(model: ModelParameters, strain: float) -> np.ndarray:
    """The circular equilibrium at ``strain`` (outer ring, then inner ring)."""
    r1, r2 = circular_equilibrium(model, strain)
    return np.vstack((ring(r1, model.N), ring(r2, model.N)))


def kick_for(model: ModelParameters) -> np.ndarray:
    """The benchmark's seeded kick of RMS ``noise.kick_amplitude`` per particle."""
    return seeded_noise(2 * model.N, NoiseParameters().kick_amplitude, SEED)


# ------------------------------------------------------------------ the methods
@dataclass(frozen=True)
class Method:
    """A relaxation loop under test.

    ``make(model, positions, a2, tolerance)`` builds an object with the step
    API of :class:`~mdwrinkle.protocols.quasistatic.relaxation.QuasiStaticRelaxer`.
    """

    name: str
    make: Callable
    max_n: int | None = None
    openmm: bool = False


def _openmm_method(platform: str) -> Method:
    def make(model, positions, a2, tolerance):
        return QuasiStaticRelaxer(model, positions, a2, tolerance, max_residual(tolerance),
                                  platform=platform)
    return Method(f"openmm-{platform}", make, openmm=True)


def _baseline_method(name: str, max_n: int | None = None, **options) -> Method:
    def make(model, positions, a2, tolerance):
        return BaselineRelaxer(model, positions, a2, tolerance, max_residual(tolerance), **options)
    return Method(name, make, max_n=max_n)


def max_residual(tolerance: float) -> float:
    """The run's failure limit (``max_residual_factor`` tolerances)."""
    return ProtocolParameters().max_residual_factor * tolerance


def usable_platforms() -> tuple[list[str], dict[str, str]]:
    """OpenMM platforms to benchmark, and why the accelerator ones that are not were skipped."""
    installed = available_platforms()
    usable, skipped = [name for name in ("Reference", "CPU") if name in installed], {}
    model = model_for(8)
    for name in GPU_PLATFORMS:
        if name not in installed:
            skipped[name] = "not installed"
            continue
        try:
            OpenMMRings(model, circle(model, 0.0), platform=name)
        except Exception as error:  # no device, no driver: OpenMMException
            skipped[name] = f"no usable device ({str(error).splitlines()[0][:80]})"
            continue
        usable.append(name)
    return usable, skipped


def methods(platforms: list[str]) -> list[Method]:
    """Every method of the benchmark, OpenMM platforms first."""
    return [*(_openmm_method(p) for p in platforms),
            _baseline_method("scipy-lbfgs", method="L-BFGS-B", guess="extrapolated"),
            _baseline_method("scipy-lbfgs-breathing", method="L-BFGS-B", guess="breathing"),
            _baseline_method("scipy-cg", method="CG", guess="extrapolated"),
            _baseline_method("reference-cg", max_n=200, method="reference-CG", guess="extrapolated")]


# ------------------------------------------------------------------ measuring
def _evaluations(relaxer) -> float:
    """Force evaluations so far, where the relaxer counts them (public ``evaluations``), else NaN."""
    return getattr(relaxer, "evaluations", math.nan)


def run_steps(relaxer, model: ModelParameters, strain: float, delta: float, steps: int) -> dict:
    """Time ``steps`` shrink steps from the relaxer's state at ``strain``; check each with reference forces."""
    seconds, calls, worst_rms, worst_max = 0.0, 0, 0.0, 0.0
    for k in range(1, steps + 1):
        a2 = model.a2_at(strain + k * delta)
        started = time.perf_counter()
        report = relaxer.relax(a2)
        seconds += time.perf_counter() - started
        calls += report.minimizer_calls
        forces = reference.forces(relaxer.current, model, a2)
        squared = np.einsum("ij,ij->i", forces, forces)
        worst_rms = max(worst_rms, float(np.sqrt(squared.mean())))
        worst_max = max(worst_max, float(np.sqrt(squared.max())))
    return {"seconds": seconds, "calls": calls, "worst_rms": worst_rms, "worst_max": worst_max}


@dataclass
class Case:
    """One (method, N, regime, delta) measurement."""

    method: str
    n: int
    regime: str
    strain: float
    delta: float
    steps: int
    ms_per_step: list[float] = field(default_factory=list)
    evaluations_per_step: float = math.nan
    calls_per_step: float = math.nan
    worst_rms: float = 0.0
    worst_max: float = 0.0
    error: str = ""

    @property
    def median_ms(self) -> float:
        return float(np.median(self.ms_per_step)) if self.ms_per_step else math.nan


@dataclass
class KickCase:
    """The relaxation of the start's kick by one method."""

    method: str
    n: int
    regime: str
    seconds: float
    evaluations: float
    rms: float
    error: str = ""


def steps_for(settings: Settings, n: int, strain: float, delta: float, onset: float) -> int:
    """Steps of a case: the size's count, cut so that the last strain stays ONSET_MARGIN below s_c."""
    room = int(math.floor((onset - ONSET_MARGIN - strain) / delta + 1e-9))
    return max(1, min(settings.steps[n], room))


def measure_method(method: Method, model: ModelParameters, regime: str, strain: float,
                   tolerance: float, settings: Settings, onset: float) -> tuple[KickCase, list[Case]]:
    """The kick relaxation and every delta of one method at one (N, regime)."""
    a2 = model.a2_at(strain)
    relaxer = method.make(model, circle(model, strain), a2, tolerance)
    unrelaxed, seconds = relaxer.state(), []
    while True:  # repeated while cheap
        relaxer.restore(unrelaxed)
        before = _evaluations(relaxer)
        started = time.perf_counter()
        try:
            report = relaxer.relax(a2, kick=kick_for(model))
        except Exception as error:  # RunFailure: the method cannot relax the kick
            kick = KickCase(method.name, model.N, regime, time.perf_counter() - started, math.nan,
                            math.nan, error=str(error))
            return kick, []
        seconds.append(time.perf_counter() - started)
        if len(seconds) >= settings.repeats or seconds[0] > settings.kick_repeat_limit:
            break
    kick = KickCase(method.name, model.N, regime, float(np.median(seconds)),
                    _evaluations(relaxer) - before, report.rms_force)
    relaxer.forget_history()
    start = relaxer.state()
    cases = []
    for delta in DELTAS:
        case = Case(method.name, model.N, regime, strain, delta,
                    steps_for(settings, model.N, strain, delta, onset))
        try:
            for _ in range(settings.repeats):
                relaxer.restore(start)
                before = _evaluations(relaxer)
                result = run_steps(relaxer, model, strain, delta, case.steps)
                case.ms_per_step.append(1e3 * result["seconds"] / case.steps)
                case.calls_per_step = result["calls"] / case.steps
                case.worst_rms = max(case.worst_rms, result["worst_rms"])
                case.worst_max = max(case.worst_max, result["worst_max"])
                case.evaluations_per_step = (_evaluations(relaxer) - before) / case.steps
        except Exception as error:  # RunFailure
            case.error = str(error)
        cases.append(case)
    return kick, cases


# ------------------------------------------------------------------ profile, memory, floor
#: Parts of the OpenMM loop's time in the profile: label -> (file, function).
PROFILE_PARTS = {
    "NumPy forces (guess checks)": ("reference.py", "forces"),
    "set_a2": ("openmm_system.py", "set_a2"),
    "set_positions": ("openmm_system.py", "set_positions"),
    "minimizer": ("openmm_system.py", "minimize"),
    "getState after minimizing": ("openmm_system.py", "positions_and_forces"),
}


def profile_openmm(model: ModelParameters, tolerance: float, steps: int, platform: str = "Reference") -> dict:
    """cProfile of the OpenMM loop: consecutive steps (far, delta = 1e-5) and one kick relaxation.

    Returns, for each, the wall time and the share of the profiled time in
    each of :data:`PROFILE_PARTS` (cumulative times) and the rest, plus the
    cost of one OpenMM force evaluation, one NumPy force evaluation and one
    ``set_a2``.
    """
    strain = REGIMES["far"]
    a2 = model.a2_at(strain)
    relaxer = QuasiStaticRelaxer(model, circle(model, strain), a2, tolerance, max_residual(tolerance),
                                 platform=platform)
    result = {}
    for label, action in (("kick", lambda: relaxer.relax(a2, kick=kick_for(model))),
                          ("steps", lambda: [relaxer.relax(model.a2_at(strain + k * 1e-5))
                                             for k in range(1, steps + 1)])):
        if label == "steps":
            relaxer.forget_history()
        profiler = cProfile.Profile()
        started = time.perf_counter()
        profiler.runcall(action)
        seconds = time.perf_counter() - started
        stats = pstats.Stats(profiler).stats
        profiled = sum(tt for (_, _, tt, _, _) in stats.values()) or seconds  # all profiled time
        shares = {part: sum(ct for (filename, _, name), (_, _, _, ct, _) in stats.items()
                            if filename.endswith(file) and name == function) / profiled
                  for part, (file, function) in PROFILE_PARTS.items()}
        shares["rest"] = max(0.0, 1.0 - sum(shares.values()))
        result[label] = {"seconds": seconds, "shares": shares,
                         "ms_per_step": 1e3 * seconds / (steps if label == "steps" else 1)}
    rings, x, count = relaxer.rings, relaxer.current, 20
    result["openmm_force_ms"] = _mean_ms(lambda: rings.context.getState(getForces=True), count)
    result["numpy_force_ms"] = _mean_ms(lambda: reference.forces(x, model, a2), count)
    result["set_a2_ms"] = _mean_ms(lambda: rings.set_a2(a2), count)
    return result


def _mean_ms(action: Callable, count: int) -> float:
    started = time.perf_counter()
    for _ in range(count):
        action()
    return 1e3 * (time.perf_counter() - started) / count


def resident_kib() -> float:
    """Resident set size of this process, KiB (Linux /proc; NaN elsewhere)."""
    try:
        pages = int(Path("/proc/self/statm").read_text().split()[1])
    except OSError:
        return math.nan
    return pages * os.sysconf("SC_PAGE_SIZE") / 1024.0


def memory_loop(tolerance: float, steps: int, platform: str = "Reference") -> dict:
    """RSS of the OpenMM loop at N = 200 over ``steps`` steps spanning s = 0.02 .. 0.07,
    with a kick every 1000 steps (so that the minimizer path runs too)."""
    model = model_for(200)
    strain, delta = REGIMES["far"], (REGIMES["near"] - REGIMES["far"]) / steps
    relaxer = QuasiStaticRelaxer(model, circle(model, strain), model.a2_at(strain), tolerance,
                                 max_residual(tolerance), platform=platform)
    samples, every = [], max(1, steps // 10)
    started = time.perf_counter()
    for k in range(1, steps + 1):
        kick = seeded_noise(2 * model.N, NoiseParameters().kick_amplitude, SEED, draw=k) if k % 1000 == 0 else None
        relaxer.relax(model.a2_at(strain + k * delta), kick)
        if k == 1 or k % every == 0:
            samples.append((k, resident_kib()))
    return {"steps": steps, "delta": delta, "seconds": time.perf_counter() - started, "samples": samples}


def tolerance_floor(model: ModelParameters, max_iterations: int = 10_000) -> dict:
    """Lowest RMS force OpenMM's L-BFGS reaches from the kicked circle (asked for 1e-12)."""
    strain = REGIMES["far"]
    rings = OpenMMRings(model, circle(model, strain) + kick_for(model), a2=model.a2_at(strain),
                        platform="Reference")
    rms = []
    for _ in range(2):  # a fresh restart, as the relaxer does
        rings.minimize(1e-12, max_iterations)
        rms.append(float(reference.rms_force(rings.forces())))
    return {"n": model.N, "rms_after_calls": rms,
            "automatic_tolerance": automatic_tolerance(SystemParameters(model=model))}


# ------------------------------------------------------------------ finite rate (issue 12)
#: Time step of the explicit engines (OpenMM, LAMMPS): issue 9's dt, 0.6 of the
#: stability limit 2 / lambda_max = 0.005.
EXPLICIT_DT = 0.003

#: The strain the runs stop at when no second generation came (issue 9's system: s2 ~ 0.17).
FINITE_MAX_STRAIN = 0.2

#: Hessian refactored every this many implicit steps (analysis/BENCHMARK.md: same events as 1).
IMPLICIT_JACOBIAN_EVERY = 5

#: Fewest implicit steps in a timed window.
MIN_WINDOW_STEPS = 20


@dataclass(frozen=True)
class FiniteSettings:
    """What the finite-rate part measures.

    ``full_runs``: sizes run from the circle to the second generation by
    every engine (events and wall time measured, ``seeds`` each);
    ``window``: strain of the timed window from the start at every size in
    ``sizes`` (cost per step, extrapolated to the second generation).
    """

    sizes: tuple[int, ...]
    full_runs: tuple[int, ...]
    seeds: tuple[int, ...]
    window: dict[int, float]


FINITE_QUICK = FiniteSettings(sizes=(200,), full_runs=(), seeds=(0,), window={200: 0.003})
FINITE_FULL = FiniteSettings(sizes=(200, 2000, 20_000), full_runs=(200,), seeds=(0, 1, 2, 3),
                             window={200: 0.01, 2000: 0.003, 20_000: 0.0003})


def finite_engines(platforms: list[str], lammps: bool) -> list[dict]:
    """The engines of the finite-rate table: OpenMM explicit per CPU-side platform, LAMMPS, implicit."""
    engines = [{"name": f"openmm-{p}", "engine": "openmm-explicit", "options": {"platform": p},
                "explicit": True} for p in platforms]
    if lammps:
        engines.append({"name": "lammps-brownian", "engine": "lammps", "options": {}, "explicit": True})
    engines.append({"name": "implicit", "engine": "implicit",
                    "options": {"jacobian_every": IMPLICIT_JACOBIAN_EVERY}, "explicit": False})
    return engines


def engine_time_step(engine: dict, model: ModelParameters) -> float:
    """EXPLICIT_DT, or the implicit stepper's automatic step (the run's ``dt = 0``)."""
    if engine["explicit"]:
        return EXPLICIT_DT
    return automatic_time_step(model, finite.RATE, FINITE_MAX_STRAIN)


def finite_rate(settings: FiniteSettings, platforms: list[str]) -> dict:
    """Wall time per finite-rate run, every engine, full runs and windows (see FiniteSettings)."""
    lammps, lammps_note = finite.lammps_available()
    engines = finite_engines(platforms, lammps)
    result = {"lammps": lammps_note if lammps else None, "lammps_skipped": None if lammps else lammps_note,
              "rate": finite.RATE, "temperature": finite.TEMPERATURE, "explicit_dt": EXPLICIT_DT,
              "max_strain": FINITE_MAX_STRAIN, "runs": [], "windows": []}
    for n in settings.full_runs:
        model = finite.model_for(n)
        for engine in engines:
            dt = engine_time_step(engine, model)
            for seed in settings.seeds:
                began = time.perf_counter()
                stepper = finite.make_engine(engine["engine"], model, seed, dt, **engine["options"])
                setup = time.perf_counter() - began
                row = finite.run_events(stepper, model, max_strain=FINITE_MAX_STRAIN)
                row.update(engine=engine["name"], n=n, seed=seed, dt=dt, setup_s=setup,
                           total_s=setup + row["wall_s"])
                result["runs"].append(row)
                print(f"finite N={n} {engine['name']:18s} seed {seed}: s1 {row['first_strain']} "
                      f"n1 {row['first_mode']} s2 {row['second_strain']} n2 {row['second_mode']} "
                      f"end {row['end_kind']} sE {row['end_strain']} nE {row['end_mode']} "
                      f"{row['total_s']:.1f} s", flush=True)
    for n in settings.sizes:
        model = finite.model_for(n)
        for engine in engines:
            dt = engine_time_step(engine, model)
            steps = max(MIN_WINDOW_STEPS, round(settings.window[n] / (finite.RATE * dt)))
            began = time.perf_counter()
            stepper = finite.make_engine(engine["engine"], model, 0, dt, **engine["options"])
            setup = time.perf_counter() - began
            stepper.advance(1)  # first step: lazy setup (factorization, OpenMM kernels)
            began = time.perf_counter()
            stepper.advance(steps)
            _ = stepper.positions  # the run looks at the rings after each interval
            seconds = time.perf_counter() - began
            per_step = seconds / steps
            row = {"engine": engine["name"], "n": n, "dt": dt, "steps": steps, "setup_s": setup,
                   "seconds": seconds, "steps_per_s": 1.0 / per_step,
                   "us_per_particle_step": 1e6 * per_step / (2 * n)}
            result["windows"].append(row)
            print(f"finite N={n} {engine['name']:18s} window {steps} steps of dt {dt:.4g}: "
                  f"{row['steps_per_s']:.1f} steps/s", flush=True)
    return result


def finite_second_strain(result: dict) -> float:
    """Strain the first generation ends at, to extrapolate to: the mean ``end_strain`` of the
    whole runs (the earlier of the long-wave takeover and the breakdown), else 0.17 (issue 9)."""
    strains = [r["end_strain"] for r in result["runs"] if r["end_strain"] is not None]
    return float(np.mean(strains)) if strains else 0.17


def finite_markdown(result: dict) -> list[str]:
    """Markdown lines of the finite-rate part."""
    s2 = finite_second_strain(result)
    lammps = ("LAMMPS " + result["lammps"]) if result["lammps"] else f"LAMMPS skipped ({result['lammps_skipped']})"
    lines = ["", "## Finite-rate shrink: wall time to the second generation (issue 12)", "",
             f"Issue 9's finite-mode system (R0 = 15 N / 200, a3 = 0.3, V = 50, 2, 1, J = 0.01, bond "
             f"normals), rate {result['rate']}, kT = {result['temperature']}, initial noise "
             f"{finite.AMPLITUDE}. Explicit engines at dt = {result['explicit_dt']} (OpenMM "
             "`CustomIntegrator` of the run; LAMMPS `fix brownian` gamma_t 1, `bond_style harmonic`, "
             "`angle_style cosine`, `fix adapt` on the inner r0, 1 MPI rank); implicit: "
             f"`LinearlyImplicitStepper`, automatic dt (`automatic_time_step`, max strain "
             f"{result['max_strain']}), Hessian every {IMPLICIT_JACOBIAN_EVERY} steps. {lammps}.", ""]
    if result["runs"]:
        lines += ["### Whole runs: events and wall time", "",
                  "Events read every 2e-4 of strain by the run's `EventDetector` (s1, n1: first "
                  "generation; s2, n2: its second generation) and the end of the first generation "
                  "(sE, nE, kind: the earlier of the long-wave takeover, dominant mode <= n1/4, and "
                  "the breakdown, chains crossing; nE the dominant mode then). Wall time: setup plus "
                  "the run to the end (breakdown, or both s2 and the long-wave takeover), event "
                  "checks included (the same work for every engine).", "",
                  "| N | engine | seed | dt | steps | s1 | n1 | s2 | n2 | sE | nE | kind | wall s | x LAMMPS |",
                  "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        peer = {(r["n"], r["seed"]): r["total_s"] for r in result["runs"] if r["engine"] == "lammps-brownian"}
        for r in result["runs"]:
            ratio = r["total_s"] / peer[(r["n"], r["seed"])] if (r["n"], r["seed"]) in peer else math.nan
            def show(value, digits=4):
                return "-" if value is None else (str(value) if isinstance(value, (int, str))
                                                  else _fmt(value, digits))
            lines.append(f"| {r['n']} | {r['engine']} | {r['seed']} | {r['dt']:.4g} | {r['steps']} | "
                         f"{show(r['first_strain'])} | {show(r['first_mode'])} | "
                         f"{show(r['second_strain'])} | {show(r['second_mode'])} | "
                         f"{show(r['end_strain'])} | {show(r['end_mode'])} | {show(r['end_kind'])} | "
                         f"{r['total_s']:.2f} | {_fmt(ratio)} |")
    lines += ["", "### Cost per step and time to the second generation", "",
              f"Timed window from the start (first step excluded); time to s = {s2:.4f} (the whole "
              "runs' mean sE, else issue 9's 0.17) = setup + steps to it x time per step, "
              "extrapolated for N > 200 (the cost of a step does not depend on the state for these "
              "engines).", "",
              "| N | engine | dt | steps/s | us per particle-step | setup s | steps to s2 | est. s to s2 "
              "| x LAMMPS |", "|---|---|---|---|---|---|---|---|---|"]
    estimates = {}
    for w in result["windows"]:
        steps = s2 / (result["rate"] * w["dt"])
        estimates[(w["n"], w["engine"])] = w["setup_s"] + steps / w["steps_per_s"]
    for w in result["windows"]:
        est = estimates[(w["n"], w["engine"])]
        peer = estimates.get((w["n"], "lammps-brownian"), math.nan)
        steps = s2 / (result["rate"] * w["dt"])
        lines.append(f"| {w['n']} | {w['engine']} | {w['dt']:.4g} | {_fmt(w['steps_per_s'], 4)} | "
                     f"{_fmt(w['us_per_particle_step'])} | {_fmt(w['setup_s'])} | {steps:.0f} | "
                     f"{_fmt(est, 4)} | {_fmt(est / peer)} |")
    return lines


# ------------------------------------------------------------------ whole quasi-static runs (issue 12)
#: Categories of a whole run's steps (analysis/quasistatic_engines.py).
CATEGORIES = ("circle", "kick", "post-onset")

#: Relative energy difference above which a replayed step reached another minimum than the path.
OTHER_MINIMUM = 1e-6


@dataclass(frozen=True)
class WholeRunSettings:
    """What the whole-run part measures (analysis/quasistatic_engines.py).

    ``sizes``: N per chain; ``stride``: every how many steps of a category
    (circle, kick) are replayed, by N (post-onset: every ``post_stride``);
    ``past_onset``: sizes whose schedule runs to ``quasistatic_engines.MAX_STRAIN``
    (through the collapse); the others stop 0.001 below their linear onset;
    ``engines``: by N, the engines replayed (LAMMPS only when installed);
    ``max_samples``: at most this many replayed steps per category, by N;
    ``lbfgs_paths``: sizes where the schedule is also run by the L-BFGS
    relaxer (the minimizer before issue 12) and its own post-onset states are
    replayed by the other engines (before/after on the same states).
    """

    sizes: tuple[int, ...]
    stride: dict[int, int]
    post_stride: int
    past_onset: tuple[int, ...]
    engines: dict[int, tuple[str, ...]]
    max_samples: dict[int, int]
    lbfgs_paths: tuple[int, ...] = ()


WHOLE_QUICK = WholeRunSettings(sizes=(200,), stride={200: 20}, post_stride=1, past_onset=(200,),
                               engines={200: ("newton", "lbfgs", "lammps-cg", "lammps-cg-guess")},
                               max_samples={200: 40})
WHOLE_FULL = WholeRunSettings(
    sizes=(200, 2000, 20_000), stride={200: 5, 2000: 20, 20_000: 50}, post_stride=1,
    past_onset=(200,),
    engines={200: ("newton", "lbfgs", "lbfgs-CPU", "lammps-cg", "lammps-cg-guess"),
             2000: ("newton", "lbfgs", "lbfgs-CPU", "lammps-cg", "lammps-cg-guess"),
             20_000: ("newton", "lbfgs", "lammps-cg", "lammps-cg-guess")},
    max_samples={200: 60, 2000: 8, 20_000: 2}, lbfgs_paths=(200,))


def whole_run(settings: WholeRunSettings) -> dict:
    """Each size: the schedule run by the Newton relaxer (the path), then sampled steps of each
    category replayed by every engine from the path's states; whole-run time per engine =
    sum over categories of (steps in the category) x (mean replayed time)."""
    lammps, note = finite.lammps_available()
    result = {"lammps": note if lammps else None, "lammps_skipped": None if lammps else note,
              "delta": qs_engines.DELTA, "kick_every": qs_engines.KICK_EVERY,
              "kick_amplitude": qs_engines.KICK_AMPLITUDE, "sizes": []}
    for n in settings.sizes:
        model = qs_engines.model_for(n)
        onset = linear_onset(model, max_strain=0.5).onset_strain
        max_strain = qs_engines.MAX_STRAIN if n in settings.past_onset else onset - 0.001
        began = time.perf_counter()
        path = qs_engines.record_path(model, "newton", max_strain=max_strain)
        wall = time.perf_counter() - began
        starts, seconds = path["starts"], path["seconds"]
        counts = {c: sum(s.category == c for s in starts) for c in CATEGORIES}
        picked = []
        for category in CATEGORIES:
            members = [s for s in starts if s.category == category]
            stride = settings.post_stride if category == "post-onset" else settings.stride[n]
            picked += members[::stride][:settings.max_samples[n]]
        size = {"n": n, "onset": onset, "max_strain": max_strain, "steps": len(starts), "counts": counts,
                "tolerance": qs_engines.tolerance_for(model), "path_wall_s": wall,
                "path_relax_s": float(sum(seconds)), "path_settle_s": path["settle_s"],
                "path_worst_rms": path["worst_rms"], "path_crossed": path["crossed"],
                "path_category_ms": {c: 1e3 * float(np.mean([t for s, t in zip(starts, seconds)
                                                              if s.category == c]))
                                     for c in CATEGORIES if counts[c]},
                "engines": {}}
        energies = {s.step: e for s, e in zip(starts, path["energies"])}
        for engine in settings.engines[n]:
            if engine.startswith("lammps") and not lammps:
                continue
            rows = qs_engines.replay(engine, model, picked)
            for row in rows:
                reference_energy = energies[row["step"]]
                row["other_minimum"] = bool(abs(row["energy"] - reference_energy)
                                            > OTHER_MINIMUM * max(1.0, abs(reference_energy)))
            per = {}
            for category in CATEGORIES:
                mine = [r for r in rows if r["category"] == category]
                if mine:
                    per[category] = {"sampled": len(mine),
                                     "mean_ms": 1e3 * float(np.mean([r["seconds"] for r in mine])),
                                     "max_ms": 1e3 * float(np.max([r["seconds"] for r in mine])),
                                     "worst_rms": float(np.max([r["rms"] for r in mine])),
                                     "other_minimum": int(sum(r["other_minimum"] for r in mine)),
                                     "errors": [r["error"] for r in mine if r["error"]]}
            estimate = sum(counts[c] * per[c]["mean_ms"] / 1e3 for c in per)
            size["engines"][engine] = {"categories": per, "estimated_s": estimate,
                                       "steps_per_s": len(starts) / estimate if estimate else math.nan}
            print(f"whole run N={n} {engine:10s}: " + ", ".join(
                f"{c} {v['mean_ms']:.3g} ms" for c, v in per.items())
                  + f"; whole run {estimate:.3g} s, {len(starts) / estimate:.4g} steps/s", flush=True)
        if n in settings.lbfgs_paths:
            size["lbfgs_path"] = lbfgs_path(model, [e for e in settings.engines[n]
                                                    if e in ("newton", "lammps-cg", "lammps-cg-guess")
                                                    and (lammps or not e.startswith("lammps"))])
        result["sizes"].append(size)
    result["load_average"] = list(os.getloadavg())
    return result


def lbfgs_path(model: ModelParameters, engines: list[str]) -> dict:
    """The schedule run by the L-BFGS relaxer; its post-onset steps (its own states) timed as it ran
    them, and replayed by ``engines`` from the same states."""
    path = qs_engines.record_path(model, "lbfgs")
    post = [(s, t, e) for s, t, e in zip(path["starts"], path["seconds"], path["energies"])
            if s.category == "post-onset"]
    out = {"first_generation": path["first_generation"], "crossed": path["crossed"],
           "worst_rms": path["worst_rms"], "steps": len(post),
           "lbfgs_ms": [1e3 * t for _, t, _ in post], "replays": {}}
    for engine in engines:
        rows = qs_engines.replay(engine, model, [s for s, _, _ in post])
        out["replays"][engine] = {
            "ms": [1e3 * r["seconds"] for r in rows], "worst_rms": float(np.max([r["rms"] for r in rows])),
            "other_minimum": int(sum(abs(r["energy"] - e) > OTHER_MINIMUM * max(1.0, abs(e))
                                     for r, (_, _, e) in zip(rows, post))),
            "lower_energy": int(sum(r["energy"] < e - OTHER_MINIMUM * max(1.0, abs(e))
                                    for r, (_, _, e) in zip(rows, post)))}
        print(f"L-BFGS path N={model.N}, post-onset replayed by {engine}: "
              f"{np.mean(out['replays'][engine]['ms']):.3g} ms/step (L-BFGS {np.mean(out['lbfgs_ms']):.3g})",
              flush=True)
    return out


def best_lammps(size: dict) -> float:
    """Steps per second of the faster LAMMPS loop (with or without mdwrinkle's guesses), NaN if none."""
    rates = [size["engines"][e]["steps_per_s"] for e in ("lammps-cg", "lammps-cg-guess") if e in size["engines"]]
    return max(rates) if rates else math.nan


def whole_run_markdown(result: dict) -> list[str]:
    """Markdown lines of the whole-run part."""
    lines = ["", "## Quasi-static whole runs against LAMMPS CG (issue 12)", "",
             f"Finite-mode bond-normal system (R0 = 15 N / 200, a3 = 0.3, V = 50, 50, 30, J = 0.1), "
             f"delta = {result['delta']:g}, a kick of RMS {result['kick_amplitude']:g} every "
             f"{result['kick_every']} steps, from the settled noisy circle.  Path: the Newton relaxer "
             "(`QuasiStaticRelaxer(minimizer=\"newton\")`); every engine replays sampled steps of each "
             "category from the path's states (mdwrinkle relaxers with the path's history; LAMMPS "
             "`minimize` (`min_style cg`, ftol = sqrt(2N) tolerance, etol 0) from the state plus the "
             "kick).  Residuals checked with `reference.forces`.  Whole run = sum over categories of "
             "steps x mean replayed time.  "
             + (f"LAMMPS {result['lammps']}." if result["lammps"] else
                f"LAMMPS skipped: {result['lammps_skipped']}."),
             f"Load average at the end of this part: {result['load_average'][0]:.2f}.", "",
             "Whole-run steps per second (estimated from the replayed steps) and, in brackets, the ratio "
             "to the faster LAMMPS loop:", ""]
    engines = list(dict.fromkeys(e for size in result["sizes"] for e in size["engines"]))
    lines += ["| N | steps (circle, kick, post-onset) | " + " | ".join(engines) + " |",
              "|---|---|" + "---|" * len(engines)]
    for size in result["sizes"]:
        peer = best_lammps(size)
        cells = [(f"{size['engines'][e]['steps_per_s']:.4g} ({_fmt(size['engines'][e]['steps_per_s'] / peer)})"
                  if e in size["engines"] else "-") for e in engines]
        counts = ", ".join(str(size["counts"][c]) for c in CATEGORIES)
        lines.append(f"| {size['n']} | {counts} | " + " | ".join(cells) + " |")
    lines.append("")
    for size in result["sizes"]:
        counts = size["counts"]
        lines += [f"### N = {size['n']}: s_c = {size['onset']:.4f}, {size['steps']} steps to s = "
                  f"{size['max_strain']:.4f} (" + ", ".join(f"{c} {k}" for c, k in counts.items()) + "), "
                  f"tolerance {size['tolerance']:.3g}", "",
                  f"Path (Newton, all steps): relaxation {size['path_relax_s']:.3g} s "
                  f"({size['steps'] / size['path_relax_s']:.4g} steps/s), wall with the event checks "
                  f"{size['path_wall_s']:.3g} s; worst RMS {size['path_worst_rms']:.3g}; mean ms by category "
                  + ", ".join(f"{c} {v:.3g}" for c, v in size["path_category_ms"].items()) + ".", "",
                  "| engine | category | steps in run | replayed | mean ms | max ms | worst RMS | "
                  "other minimum | whole run s (est.) | steps/s | x best LAMMPS steps/s |",
                  "|---|---|---|---|---|---|---|---|---|---|---|"]
        peer = best_lammps(size)
        for engine, data in size["engines"].items():
            for i, (category, v) in enumerate(data["categories"].items()):
                whole = (f"{data['estimated_s']:.3g} | {data['steps_per_s']:.4g} | "
                         f"{_fmt(data['steps_per_s'] / peer)}") if i == 0 else " | | "
                errors = f" ({len(v['errors'])} failed)" if v["errors"] else ""
                lines.append(f"| {engine} | {category} | {counts[category]} | {v['sampled']}{errors} | "
                             f"{v['mean_ms']:.3g} | {v['max_ms']:.3g} | {v['worst_rms']:.3g} | "
                             f"{v['other_minimum']} | {whole} |")
        lines.append("")
        lp = size.get("lbfgs_path")
        if lp:
            lines += [f"Post-onset before/after on the same states (N = {size['n']}): the schedule run by the "
                      f"L-BFGS relaxer (first generation {lp['first_generation']}, chains crossed at s = "
                      f"{lp['crossed']}, worst RMS {lp['worst_rms']:.3g}); its {lp['steps']} post-onset steps as "
                      "it ran them, and replayed from its states:", "",
                      "| engine | mean ms/step | median | max | worst RMS | other minimum (of which lower energy) |",
                      "|---|---|---|---|---|---|",
                      f"| lbfgs (its own run) | {np.mean(lp['lbfgs_ms']):.4g} | {np.median(lp['lbfgs_ms']):.4g} | "
                      f"{np.max(lp['lbfgs_ms']):.4g} | {lp['worst_rms']:.3g} | - |"]
            for engine, r in lp["replays"].items():
                lines.append(f"| {engine} | {np.mean(r['ms']):.4g} | {np.median(r['ms']):.4g} | "
                             f"{np.max(r['ms']):.4g} | {r['worst_rms']:.3g} | {r['other_minimum']} "
                             f"({r['lower_energy']}) |")
            lines.append("")
    return lines


# ------------------------------------------------------------------ report
def machine() -> dict:
    """The machine and software the numbers come from."""
    cpu = "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"nproc": os.cpu_count(), "cpu": cpu, "python": _platform.python_version(),
            "openmm": openmm.__version__, "numpy": np.__version__, "scipy": scipy.__version__,
            "platforms": available_platforms(), "load_average": list(os.getloadavg()),
            "blas_threads": os.environ.get("OPENBLAS_NUM_THREADS")}


def scaling_exponents(cases: list[Case]) -> dict[str, float]:
    """Least-squares slope of log(ms/step) against log N per (method, regime, delta), where >= 3 sizes."""
    groups: dict[tuple, list[tuple[int, float]]] = {}
    for c in cases:
        if not c.error and c.ms_per_step:
            groups.setdefault((c.method, c.regime, c.delta), []).append((c.n, c.median_ms))
    slopes = {}
    for (name, regime, delta), points in groups.items():
        if len(points) >= 3:
            n, ms = np.array(points, dtype=float).T
            slopes[f"{name} {regime} delta={delta:g}"] = float(np.polyfit(np.log(n), np.log(ms), 1)[0])
    return slopes


def _platform_comparison(cases: list[Case], kicks: list[dict]) -> list[str]:
    """Markdown lines: time on CPU over time on Reference, per N, for steps and kicks."""
    if not any(c.method == "openmm-CPU" for c in cases):
        return []
    lines = ["", "## OpenMM CPU against Reference", "",
             "Time on CPU divided by time on Reference (> 1: Reference is faster).", "",
             "| N | consecutive steps (median over regimes and deltas) | kick relaxation (median over regimes) |",
             "|---|---|---|"]
    for n in sorted({c.n for c in cases}):
        def ratio(values):
            ref = [v for m, v in values if m == "openmm-Reference"]
            cpu = [v for m, v in values if m == "openmm-CPU"]
            return float(np.median(cpu) / np.median(ref)) if ref and cpu else math.nan
        steps = ratio([(c.method, c.median_ms) for c in cases if c.n == n and not c.error])
        kick = ratio([(k["method"], k["seconds"]) for k in kicks if k["n"] == n and not k["error"]])
        lines.append(f"| {n} | {_fmt(steps)} | {_fmt(kick)} |")
    return lines


def _fmt(value: float, digits: int = 3) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def markdown(results: dict) -> str:
    """The benchmark's tables as markdown."""
    m = results["machine"]
    lines = [
        "# Benchmark: quasi-static shrink steps and the finite-rate shrink", "",
        f"Command: `{results['command']}`  ",
        f"Machine: {m['nproc']} CPUs ({m['cpu']}), load average at start {m['load_average'][0]:.2f} "
        f"(shared), Python {m['python']}, OpenMM {m['openmm']}, NumPy {m['numpy']}, SciPy {m['scipy']}, "
        f"BLAS threads {m['blas_threads']}  ",
        f"OpenMM platforms benchmarked: {', '.join(results['platforms'])}; skipped: "
        + (", ".join(f"{k} ({v})" for k, v in results["skipped_platforms"].items()) or "none") + "  "]
    if "cases" in results:
        lines += quasi_static_markdown(results)
    if "whole_run" in results:
        lines += whole_run_markdown(results["whole_run"])
    if "finite_rate" in results:
        lines += finite_markdown(results["finite_rate"])
    lines += ["", f"Load average at the end: {results['load_average_end'][0]:.2f}.  Total {results['seconds']:.0f} s.", ""]
    return "\n".join(lines)


def quasi_static_markdown(results: dict) -> list[str]:
    """Markdown lines of the quasi-static part."""
    tol = results["tolerance"]
    lines = [
        "Model: Fig. 5 (R0 = 15, a3 = 0.3, J = 0.5, V = 50/2/30, neighbor); linear onset s_c = "
        + ", ".join(f"{o['onset']:.4f} (N = {n}, mode {o['mode']})" for n, o in results["onsets"].items()) + "  ",
        f"Convergence (every method, every step): RMS force per particle <= {tol:.3g} "
        f"(the run's automatic tolerance at N = 200); failure above {max_residual(tol):.3g}. "
        "Worst RMS / max |F| below are from the NumPy reference forces after each step.  ",
        f"Start: circular equilibrium + one kick of RMS {NoiseParameters().kick_amplitude:g} relaxed by the "
        f"method, history forgotten; repeats: {results['repeats']} (median, range).", "",
        "## Consecutive shrink steps", "",
        "| N | regime (s) | delta | method | steps/s | ms/step (range) | evals/step | minimizer calls/step "
        f"| worst RMS | worst max | x {BASELINE} |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    cases = [Case(**c) for c in results["cases"]]
    baseline = {(c.n, c.regime, c.delta): c.median_ms for c in cases if c.method == BASELINE and not c.error}
    for c in cases:
        if c.error:
            lines.append(f"| {c.n} | {c.regime} ({c.strain:g}) | {c.delta:g} | {c.method} | failed: "
                         f"{c.error[:90]} | | | | | | |")
            continue
        ratio = baseline.get((c.n, c.regime, c.delta), math.nan) / c.median_ms
        converged = "" if c.worst_rms <= tol * (1 + 1e-9) else " (above tol)"
        lines.append(
            f"| {c.n} | {c.regime} ({c.strain:g}) | {c.delta:g} | {c.method} | {_fmt(1e3 / c.median_ms)} "
            f"| {_fmt(c.median_ms)} ({_fmt(min(c.ms_per_step))}-{_fmt(max(c.ms_per_step))}) "
            f"| {_fmt(c.evaluations_per_step)} | {_fmt(c.calls_per_step)} | {_fmt(c.worst_rms)}{converged} "
            f"| {_fmt(c.worst_max)} | {_fmt(ratio)} |")
    lines += ["", f"{len(cases)} cases; steps per case: "
              + ", ".join(f"N = {n}: {s}" for n, s in results["steps"].items())
              + f" (fewer where the strain would come within {ONSET_MARGIN} of s_c).", "",
              "## Relaxing one kick (the start of every case)", "",
              f"Median of up to {results['repeats']} repeats (one where the first took over "
              f"{results['kick_repeat_limit']:g} s).", "",
              "| N | regime | method | seconds | force evaluations | final RMS |", "|---|---|---|---|---|---|"]
    for k in results["kicks"]:
        status = f" ({k['error'][:80]})" if k["error"] else ""
        lines.append(f"| {k['n']} | {k['regime']} | {k['method']} | {_fmt(k['seconds'])} "
                     f"| {_fmt(k['evaluations'], 5)} | {_fmt(k['rms'])}{status} |")
    lines += _platform_comparison(cases, results["kicks"])
    if results["scaling"]:
        lines += ["", "## Cost per step against N", "",
                  "Least-squares exponent b of ms/step ~ N^b over the sizes measured.", "",
                  "| method, regime, delta | b |", "|---|---|"]
        lines += [f"| {k} | {v:.2f} |" for k, v in results["scaling"].items()]
    parts = list(PROFILE_PARTS) + ["rest"]
    lines += ["", "## Where the OpenMM loop's time goes (cProfile, Reference)", "",
              "Share of the profiled time (cumulative) per part; then the cost of one OpenMM force "
              "evaluation (`getState`), one NumPy force evaluation and one `set_a2`.", "",
              "| N | what | ms | " + " | ".join(parts) + " | OpenMM forces (ms) | NumPy forces (ms) | set_a2 (ms) |",
              "|---|---|---|" + "---|" * len(parts) + "---|---|---|"]
    for n, p in results["profile"].items():
        for label in ("steps", "kick"):
            shares = p[label]["shares"]
            lines.append(f"| {n} | {'per step (far, 1e-5)' if label == 'steps' else 'one kick'} "
                         f"| {_fmt(p[label]['ms_per_step'])} | "
                         + " | ".join(f"{shares.get(part, 0.0):.0%}" for part in parts)
                         + f" | {_fmt(p['openmm_force_ms'])} | {_fmt(p['numpy_force_ms'])} | {_fmt(p['set_a2_ms'])} |")
    mem = results["memory"]
    first, last = mem["samples"][0][1], mem["samples"][-1][1]
    lines += ["", "## Memory (OpenMM loop, Reference, N = 200)", "",
              f"{mem['steps']} steps of delta = {mem['delta']:.3g} from s = 0.02 to 0.07, a kick every 1000 steps, "
              f"{mem['seconds']:.1f} s: resident set {first / 1024:.1f} MiB after step 1, "
              f"{last / 1024:.1f} MiB at the end ({last - first:+.0f} KiB).", "",
              "| step | RSS (MiB) |", "|---|---|"]
    lines += [f"| {k} | {v / 1024:.2f} |" for k, v in mem["samples"]]
    if results.get("floor"):
        lines += ["", "## Lowest RMS force OpenMM's L-BFGS reaches (Reference, asked for 1e-12)", "",
                  "| N | after 1, 2 calls | automatic tolerance of the run |", "|---|---|---|"]
        lines += [f"| {f['n']} | {', '.join(_fmt(r) for r in f['rms_after_calls'])} "
                  f"| {_fmt(f['automatic_tolerance'])} |" for f in results["floor"]]
    return lines


def quasi_static(settings: Settings, platforms: list[str], results: dict) -> None:
    """The quasi-static part: every method, size, regime and delta; profile, memory, floor."""
    tolerance = results["tolerance"]
    results.update({"repeats": settings.repeats, "kick_repeat_limit": settings.kick_repeat_limit,
                    "steps": {str(n): settings.steps[n] for n in settings.sizes},
                    "onsets": {}, "cases": [], "kicks": []})
    for n in settings.sizes:
        model = model_for(n)
        onset = linear_onset(model, max_strain=0.5)
        results["onsets"][str(n)] = {"onset": onset.onset_strain, "mode": onset.mode}
        for method in methods(platforms):
            if method.max_n is not None and n > method.max_n:
                continue
            for regime, strain in REGIMES.items():
                kick, cases = measure_method(method, model, regime, strain, tolerance, settings,
                                             onset.onset_strain)
                results["kicks"].append(dataclasses.asdict(kick))
                for case in cases:
                    results["cases"].append(dataclasses.asdict(case))
                    print(f"N={n:6d} {regime:4s} delta={case.delta:g} {method.name:22s} "
                          + (f"failed: {case.error[:60]}" if case.error else
                             f"{case.median_ms:9.3f} ms/step  evals/step {_fmt(case.evaluations_per_step):>6s}  "
                             f"worst RMS {_fmt(case.worst_rms)}"), flush=True)
    results["scaling"] = scaling_exponents([Case(**c) for c in results["cases"]])
    results["profile"] = {str(n): profile_openmm(model_for(n), tolerance, settings.steps[n])
                          for n in settings.profile_sizes}
    results["memory"] = memory_loop(tolerance, settings.memory_steps)
    if settings.floor:
        results["floor"] = [tolerance_floor(model_for(n)) for n in settings.sizes]


def run(settings: Settings | None, out: Path, command: str,
        finite_settings: FiniteSettings | None = FINITE_QUICK,
        whole_settings: WholeRunSettings | None = WHOLE_QUICK) -> dict:
    """Measure everything, print the main table, write ``out/benchmark.md`` and ``out/benchmark.json``.

    ``settings = None`` skips the quasi-static step part (``--finite-only``, ``--whole-run-only``),
    ``finite_settings = None`` the finite-rate part, ``whole_settings = None`` the whole runs.
    """
    started = time.perf_counter()
    platforms, skipped = usable_platforms()
    results = {"command": command, "machine": machine(), "tolerance": benchmark_tolerance(),
               "platforms": platforms, "skipped_platforms": skipped}
    if settings is not None:
        quasi_static(settings, platforms, results)
    if whole_settings is not None:
        results["whole_run"] = whole_run(whole_settings)
    if finite_settings is not None:
        results["finite_rate"] = finite_rate(finite_settings, [p for p in platforms if p in ("Reference", "CPU")])
    results["load_average_end"] = list(os.getloadavg())
    results["seconds"] = time.perf_counter() - started
    out.mkdir(parents=True, exist_ok=True)
    text = markdown(results)
    (out / "benchmark.md").write_text(text)
    (out / "benchmark.json").write_text(json.dumps(results, indent=1))
    print(f"wrote {out / 'benchmark.md'} and benchmark.json ({results['seconds']:.0f} s)")
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 200 and 600, few steps (< 1 min)")
    parser.add_argument("--out", type=Path, default=OUTPUT, help="output folder (default analysis/output)")
    parser.add_argument("--repeats", type=int, default=None, help="repetitions of each case")
    parser.add_argument("--finite-only", action="store_true",
                        help="only the finite-rate part (issue 12), not the quasi-static one")
    parser.add_argument("--whole-run-only", action="store_true",
                        help="only the quasi-static whole runs against LAMMPS CG (issue 12)")
    parser.add_argument("--issue12", action="store_true",
                        help="both issue-12 parts in one run: the finite-rate engines and the "
                             "quasi-static whole runs (not the issue-6 step tables)")
    parser.add_argument("--paper-cg", action="store_true",
                        help="only issue 16's paper_cg benchmark (analysis/paper_cg_benchmark.py): "
                             "whole runs and per-step against LAMMPS minimize cg with an energy rule")
    parser.add_argument("--goals", action="store_true",
                        help="issue 18's goals, whole processes against LAMMPS (analysis/goals.py; "
                             "writes <out>/goals/goals.md)")
    args = parser.parse_args(argv)
    command = "python analysis/benchmark.py " + " ".join(sys.argv[1:] if argv is None else argv)
    if args.paper_cg:
        import paper_cg_benchmark

        paper_cg_benchmark.run(args.quick, args.out, command.strip())
        return 0
    if args.goals:
        import goals  # analysis/

        return goals.main(["--out", str(args.out / "goals")] + (["--tiny"] if args.quick else []))
    settings = QUICK if args.quick else FULL
    if args.repeats:
        settings = dataclasses.replace(settings, repeats=args.repeats)
    finite_settings = FINITE_QUICK if args.quick else FINITE_FULL
    whole_settings = WHOLE_QUICK if args.quick else WHOLE_FULL
    if args.finite_only:
        settings, whole_settings = None, None
    if args.whole_run_only:
        settings, finite_settings = None, None
    if args.issue12:
        settings = None
    run(settings, args.out, command.strip(), finite_settings, whole_settings)
    return 0


if __name__ == "__main__":
    sys.exit(main())

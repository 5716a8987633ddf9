"""Benchmark of the quasi-static shrink step: mdwrinkle's OpenMM relaxer against NumPy/SciPy loops.

Only public names of the package are used (no private attributes, no
monkey-patching); the hand-written SciPy loop is
:class:`analysis.lib.scipy_baseline.BaselineRelaxer`.

What is timed.  Shrink steps ``a2 -> a2 - delta a2_0`` of the Fig. 5 model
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
* ``scipy-lbfgs`` / ``scipy-cg``: :class:`analysis.lib.scipy_baseline.BaselineRelaxer`,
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
column reads n/a.  Also measured: where the OpenMM loop's time goes (cProfile),
its resident memory over a long loop, the Reference/CPU crossover and the
lowest RMS force OpenMM's L-BFGS reaches (full mode).

BLAS is limited to one thread (:mod:`analysis.lib.single_thread_blas`, imported
before NumPy).

Usage, from the repository root::

    .venv/bin/python -m analysis.bench_steps_vs_scipy --quick   # N = 200, 600, few steps
    .venv/bin/python -m analysis.bench_steps_vs_scipy           # N = 200, 600, 2000, 10^4

Writes ``<out>/bench_steps_vs_scipy.md`` and ``.json``; ``--out`` defaults to
``$MDWRINKLE_ANALYSIS_OUT`` or analysis/output.  Timings are wall clock on
whatever else the machine runs (its load average is recorded).
``python -m analysis.benchmark`` runs this benchmark with the two others.
"""

from __future__ import annotations

import analysis.lib.single_thread_blas  # noqa: F401  (before NumPy)

import argparse
import cProfile
import dataclasses
import math
import pstats
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from analysis.lib import benchmark_report
from analysis.lib.machine import resident_kib
from analysis.lib.paths import default_output
from analysis.lib.scipy_baseline import BaselineRelaxer
from analysis.lib.tables import fmt, markdown_table
from analysis.lib.timing import mean_ms
from mdwrinkle.config.schema import ModelParameters, NoiseParameters, ProtocolParameters, SystemParameters
from mdwrinkle.model import reference
from mdwrinkle.model.geometry import ring, seeded_noise
from mdwrinkle.model.openmm_system import OpenMMRings
from mdwrinkle.protocols.quasistatic.relaxation import QuasiStaticRelaxer
from mdwrinkle.protocols.quasistatic.stepper import automatic_tolerance
from mdwrinkle.theory.stability import circular_equilibrium, linear_onset

#: The report's file name (``<out>/<STEM>.md``, ``.json``) and title.
STEM = "bench_steps_vs_scipy"
TITLE = "Benchmark: quasi-static shrink steps against NumPy/SciPy loops"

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
#: The test's structure check (tests/test_benchmark_quick.py): every method and table at
#: sizes small enough for seconds.
TINY = Settings(sizes=(48, 96), steps={48: 4, 96: 3}, repeats=1, memory_steps=200,
                profile_sizes=(48,), floor=False, kick_repeat_limit=0.1)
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
    result["openmm_force_ms"] = mean_ms(lambda: rings.context.getState(getForces=True), count)
    result["numpy_force_ms"] = mean_ms(lambda: reference.forces(x, model, a2), count)
    result["set_a2_ms"] = mean_ms(lambda: rings.set_a2(a2), count)
    return result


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



# ------------------------------------------------------------------ report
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

    def ratio(values):
        ref = [v for m, v in values if m == "openmm-Reference"]
        cpu = [v for m, v in values if m == "openmm-CPU"]
        return float(np.median(cpu) / np.median(ref)) if ref and cpu else math.nan

    rows = [[n, fmt(ratio([(c.method, c.median_ms) for c in cases if c.n == n and not c.error])),
             fmt(ratio([(k["method"], k["seconds"]) for k in kicks if k["n"] == n and not k["error"]]))]
            for n in sorted({c.n for c in cases})]
    return ["", "## OpenMM CPU against Reference", "",
            "Time on CPU divided by time on Reference (> 1: Reference is faster).", ""] + markdown_table(
        ["N", "consecutive steps (median over regimes and deltas)", "kick relaxation (median over regimes)"], rows)


def _case_row(c: Case, tolerance: float, baseline: dict) -> list[str]:
    """A row of the consecutive-steps table."""
    head = [c.n, f"{c.regime} ({c.strain:g})", f"{c.delta:g}", c.method]
    if c.error:
        return head + [f"failed: {c.error[:90]}"] + [""] * 6
    ratio = baseline.get((c.n, c.regime, c.delta), math.nan) / c.median_ms
    converged = "" if c.worst_rms <= tolerance * (1 + 1e-9) else " (above tol)"
    return head + [fmt(1e3 / c.median_ms),
                   f"{fmt(c.median_ms)} ({fmt(min(c.ms_per_step))}-{fmt(max(c.ms_per_step))})",
                   fmt(c.evaluations_per_step), fmt(c.calls_per_step), f"{fmt(c.worst_rms)}{converged}",
                   fmt(c.worst_max), fmt(ratio)]


def markdown_lines(results: dict) -> list[str]:
    """The report's markdown lines (after the header)."""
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
    ]
    cases = [Case(**c) for c in results["cases"]]
    baseline = {(c.n, c.regime, c.delta): c.median_ms for c in cases if c.method == BASELINE and not c.error}
    lines += markdown_table(
        ["N", "regime (s)", "delta", "method", "steps/s", "ms/step (range)", "evals/step", "minimizer calls/step",
         "worst RMS", "worst max", f"x {BASELINE}"], [_case_row(c, tol, baseline) for c in cases])
    lines += ["", f"{len(cases)} cases; steps per case: "
              + ", ".join(f"N = {n}: {s}" for n, s in results["steps"].items())
              + f" (fewer where the strain would come within {ONSET_MARGIN} of s_c).", "",
              "## Relaxing one kick (the start of every case)", "",
              f"Median of up to {results['repeats']} repeats (one where the first took over "
              f"{results['kick_repeat_limit']:g} s).", ""]
    lines += markdown_table(
        ["N", "regime", "method", "seconds", "force evaluations", "final RMS"],
        [[k["n"], k["regime"], k["method"], fmt(k["seconds"]), fmt(k["evaluations"], 5),
          fmt(k["rms"]) + (f" ({k['error'][:80]})" if k["error"] else "")] for k in results["kicks"]])
    lines += _platform_comparison(cases, results["kicks"])
    if results["scaling"]:
        lines += ["", "## Cost per step against N", "",
                  "Least-squares exponent b of ms/step ~ N^b over the sizes measured.", ""]
        lines += markdown_table(["method, regime, delta", "b"], [[k, f"{v:.2f}"] for k, v in results["scaling"].items()])
    parts = list(PROFILE_PARTS) + ["rest"]
    lines += ["", "## Where the OpenMM loop's time goes (cProfile, Reference)", "",
              "Share of the profiled time (cumulative) per part; then the cost of one OpenMM force "
              "evaluation (`getState`), one NumPy force evaluation and one `set_a2`.", ""]
    lines += markdown_table(
        ["N", "what", "ms", *parts, "OpenMM forces (ms)", "NumPy forces (ms)", "set_a2 (ms)"],
        [[n, "per step (far, 1e-5)" if label == "steps" else "one kick", fmt(p[label]["ms_per_step"]),
          *(f"{p[label]['shares'].get(part, 0.0):.0%}" for part in parts),
          fmt(p["openmm_force_ms"]), fmt(p["numpy_force_ms"]), fmt(p["set_a2_ms"])]
         for n, p in results["profile"].items() for label in ("steps", "kick")])
    mem = results["memory"]
    first, last = mem["samples"][0][1], mem["samples"][-1][1]
    lines += ["", "## Memory (OpenMM loop, Reference, N = 200)", "",
              f"{mem['steps']} steps of delta = {mem['delta']:.3g} from s = 0.02 to 0.07, a kick every 1000 steps, "
              f"{mem['seconds']:.1f} s: resident set {first / 1024:.1f} MiB after step 1, "
              f"{last / 1024:.1f} MiB at the end ({last - first:+.0f} KiB).", ""]
    lines += markdown_table(["step", "RSS (MiB)"], [[k, f"{v / 1024:.2f}"] for k, v in mem["samples"]])
    if results.get("floor"):
        lines += ["", "## Lowest RMS force OpenMM's L-BFGS reaches (Reference, asked for 1e-12)", ""]
        lines += markdown_table(
            ["N", "after 1, 2 calls", "automatic tolerance of the run"],
            [[f["n"], ", ".join(fmt(r) for r in f["rms_after_calls"]), fmt(f["automatic_tolerance"])]
             for f in results["floor"]])
    return lines


def measure(settings: Settings, platforms: list[str]) -> dict:
    """The quasi-static step benchmark: every method, size, regime and delta; profile, memory,
    floor.  Returns the results (``tolerance``, ``cases``, ``kicks``, ``profile``, ...)."""
    tolerance = benchmark_tolerance()
    results = {"tolerance": tolerance, "repeats": settings.repeats,
               "kick_repeat_limit": settings.kick_repeat_limit,
               "steps": {str(n): settings.steps[n] for n in settings.sizes},
               "onsets": {}, "cases": [], "kicks": []}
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
                             f"{case.median_ms:9.3f} ms/step  evals/step {fmt(case.evaluations_per_step):>6s}  "
                             f"worst RMS {fmt(case.worst_rms)}"), flush=True)
    results["scaling"] = scaling_exponents([Case(**c) for c in results["cases"]])
    results["profile"] = {str(n): profile_openmm(model_for(n), tolerance, settings.steps[n])
                          for n in settings.profile_sizes}
    results["memory"] = memory_loop(tolerance, settings.memory_steps)
    if settings.floor:
        results["floor"] = [tolerance_floor(model_for(n)) for n in settings.sizes]
    return results


def settings_for(quick: bool, repeats: int | None = None, tiny: bool = False) -> Settings:
    """TINY, QUICK or FULL, with ``repeats`` repetitions of each case where given."""
    settings = TINY if tiny else QUICK if quick else FULL
    return dataclasses.replace(settings, repeats=repeats) if repeats else settings


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="N = 200 and 600, few steps")
    parser.add_argument("--out", type=Path, default=default_output(),
                        help="output folder (default: $MDWRINKLE_ANALYSIS_OUT or analysis/output)")
    parser.add_argument("--repeats", type=int, default=None, help="repetitions of each case")
    args = parser.parse_args(argv)
    command = f"python -m analysis.{STEM} " + " ".join(sys.argv[1:] if argv is None else argv)
    results = benchmark_report.start(command.strip())
    results.update(measure(settings_for(args.quick, args.repeats), results["platforms"]))
    benchmark_report.write(results, args.out, STEM, benchmark_report.header(results, TITLE) + markdown_lines(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())

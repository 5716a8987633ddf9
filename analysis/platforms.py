"""Which engine and OpenMM platform each protocol should run on.

Every protocol takes its energies and forces from one engine
(:mod:`mdwrinkle.model.engine`: ``protocol.engine = "openmm"`` on
``protocol.platform``, or ``"reference"``, the NumPy reference).  This script
measures, for each protocol and N:

* **force evaluation**: one ``Engine.energy_and_forces`` call (one OpenMM
  ``getState`` with energy and forces, or one NumPy evaluation) at a noisy
  circle, the median of repeated calls;
* **run step**: one ``Stepper.advance`` to the next strain of the run's grid
  (``protocol.delta``, the protocol's default: 1e-5 for quasistatic and
  paper_cg, 5e-4 for finite_rate), from the state where the protocol does real
  work: the closed-form circular equilibrium at strain :data:`WORK_STRAIN`
  (below the linear onset s_c = 0.0892 of the default model at N = 200,
  and below it at every N measured), and every timed step carries a seeded
  kick of RMS ``noise.kick_amplitude`` (the run's symmetry-breaking kick, a
  different one per step) for the protocols that take kicks, so that a
  minimizer has to relax it (the typical step of the circular branch; an
  unkicked step there is accepted from its extrapolated guess with no
  minimization); the finite-rate dynamics does the same work at any state.
  The mean over the timed steps is shown with the protocol's work per step
  in its own unit (minimizer calls, time steps, CG iterations);

on engine ``openmm`` with the platforms Reference and CPU (and CUDA, OpenCL
when OpenMM has them with a device; skipped otherwise) and on engine
``reference``.  The model is the default system's (finite-mode reading,
bond normals, J = 0.01, V = 50, 2, 1) with R0 = 15 N / 200 (same spacing at
every N).

**Agreement** (on unless ``--no-agreement``): for each protocol a small
system (N = 100) is run past its first generation on Reference and on CPU
(paper_cg with the run's kicks, ``noise.symmetry_breaking = "kick"``: with
its default, no kicks, the circle outlives the strain range); the events must
agree within :data:`EVENT_STRAIN_TOLERANCE` of strain with the same mode.  A
protocol that fails on CPU (e.g. cannot converge to its tolerance) is
reported as such.  (The force table shows each platform's precision for this
System: OpenMM's CPU platform computes these bonded forces in double
precision, as Reference does.)

**Before/after** (``--trees NAME=DIR[@KIND,...] ...``): whole runs
(``run_shrink``, as a user starts them) of each protocol on one system, in a
subprocess per tree with ``PYTHONPATH=DIR``, trees alternating, so the same
load falls on every tree; ``@KIND,...`` limits a tree to those protocol
kinds (e.g. a tree older than paper_cg to the others).

**GPU** (``--gpu``): the same tables and the events on CUDA and OpenCL beside Reference
(precision ``double`` where a minimizer converges to a force tolerance,
``mixed`` for the finite-rate dynamics, :data:`GPU_PRECISION`; set as the
platform's default ``Precision`` before any context is made); without such a
platform with a device it prints why and exits 0.

Usage::

    python -m analysis.platforms --tiny            # the test: N = 24, seconds
    python -m analysis.platforms --quick           # N = 200, 2000 (~10 min loaded, events included)
    python -m analysis.platforms                   # N = 200, 2000, 20000 (~25 min loaded)
    python -m analysis.platforms --gpu --quick     # CUDA/OpenCL beside Reference (exits 0 without)
    python -m analysis.platforms --quick --no-tables --no-agreement --trees
        before=DIR_8a4a58a@quasistatic,finite_rate before_cg=DIR_b2be6f4@paper_cg engine=.

Writes ``<out>/platforms.md`` and ``<out>/platforms.json`` (``--out``,
default analysis/output/).  Timings are wall clock on whatever else runs
(the load average is recorded).
"""

from __future__ import annotations

import analysis.lib.single_thread_blas  # noqa: F401  (before NumPy)

import os

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import openmm

from analysis.lib.machine import uptime
from analysis.lib.openmm_platforms import usable
from analysis.lib.paths import default_output
from analysis.lib.tables import markdown_table

from mdwrinkle.model import reference
from mdwrinkle.model.engine import make_engine
from mdwrinkle.errors import MdwrinkleError
from mdwrinkle.model.geometry import ring, seeded_noise
from mdwrinkle.config.schema import SystemParameters, default_system
from mdwrinkle.theory.stability import circular_equilibrium
from mdwrinkle.protocols import make_stepper

OUTPUT = default_output()

#: The protocols measured: name -> protocol keys.
PROTOCOLS = {
    "quasistatic newton": {"kind": "quasistatic", "minimizer": "newton"},
    "quasistatic lbfgs": {"kind": "quasistatic", "minimizer": "lbfgs"},
    "finite_rate implicit": {"kind": "finite_rate", "scheme": "implicit"},
    "finite_rate explicit": {"kind": "finite_rate", "scheme": "explicit"},
    "paper_cg": {"kind": "paper_cg"},
}

#: OpenMM platforms on a CPU, and those that need a GPU (measured where they exist).
CPU_PLATFORMS = ("Reference", "CPU")
GPU_PLATFORMS = ("CUDA", "OpenCL")

#: CUDA/OpenCL precision per protocol: double where a minimizer converges to a force
#: tolerance; mixed is enough for the dynamics (its noise is far above round-off).
GPU_PRECISION = {"finite_rate explicit": "mixed", "finite_rate implicit": "mixed"}

#: Strain of the timed states: below the linear onset s_c = 0.0892 of the default model
#: at N = 200 (``mdwrinkle stability``; s_c falls slowly with N at fixed spacing), where
#: an unstable circle would make the timing that of the onset event, not of a step.
WORK_STRAIN = 0.07

#: Seed of the kick added to the timed start.
SEED = 7

#: Events on CPU and Reference must agree this closely (the platforms' requirement: "within 1e-4").
EVENT_STRAIN_TOLERANCE = 1e-4


@dataclass(frozen=True)
class Settings:
    """What one run of the script measures."""

    sizes: tuple[int, ...]
    steps: dict[int, int]
    #: ``(protocol, engine label)`` -> the largest N timed (SciPy's L-BFGS-B on the NumPy
    #: engine, the validator: 6-14 s a kicked step at N = 200 on a loaded 2-core machine);
    #: absent: every N.
    max_n: dict[tuple[str, str], int]
    agreement_n: int
    #: Protocols whose events are compared (None: all).
    agreement_protocols: tuple[str, ...] | None
    #: By protocol kind: the runs' max_strain and delta.
    agreement_max_strain: dict[str, float]
    agreement_delta: dict[str, float]
    whole_run_n: int


TINY = Settings(sizes=(24,), steps={24: 2}, max_n={}, agreement_n=24,
                agreement_protocols=("quasistatic newton",),
                agreement_max_strain={"quasistatic": 0.13, "paper_cg": 0.13, "finite_rate": 0.2},
                agreement_delta={"quasistatic": 1e-3, "paper_cg": 1e-3, "finite_rate": 1e-3},
                whole_run_n=24)
QUICK = Settings(sizes=(200, 2000), steps={200: 3, 2000: 2},
                 max_n={("quasistatic lbfgs", "NumPy reference"): 200}, agreement_n=100,
                 agreement_protocols=None,
                 agreement_max_strain={"quasistatic": 0.1, "paper_cg": 0.1, "finite_rate": 0.2},
                 agreement_delta={"quasistatic": 1e-4, "paper_cg": 1e-4, "finite_rate": 5e-4},
                 whole_run_n=200)
FULL = Settings(sizes=(200, 2000, 20_000), steps={200: 3, 2000: 2, 20_000: 1},
                max_n={("quasistatic lbfgs", "NumPy reference"): 200},
                agreement_n=100, agreement_protocols=None,
                agreement_max_strain={"quasistatic": 0.1, "paper_cg": 0.1, "finite_rate": 0.2},
                agreement_delta={"quasistatic": 5e-5, "paper_cg": 5e-5, "finite_rate": 5e-4},
                whole_run_n=200)


# ------------------------------------------------------------------ systems
def system_for(n: int, protocol: str, engine: str = "openmm", platform: str = "Reference",
               **protocol_keys) -> SystemParameters:
    """The default model at ``n`` particles per chain (R0 = 15 n / 200) under ``protocol``."""
    base = default_system()
    model = {"N": n, "R0": base.model.R0 * n / 200}
    # a run's records are not kept here: no reports, frames or checkpoints to budget memory for
    keys = {"delta": 0.0, **PROTOCOLS[protocol], "engine": engine, "platform": platform,
            "max_strain": 0.1, "report_every": 10**6, "trajectory_every": 10**6,
            "checkpoint_every": 10**6, **protocol_keys}
    return base.replace(model=model, protocol=keys)


def work_state(system: SystemParameters) -> np.ndarray:
    """The circular equilibrium at :data:`WORK_STRAIN` plus a seeded kick."""
    model = system.model
    r1, r2 = circular_equilibrium(model, WORK_STRAIN)
    circle = np.vstack((ring(r1, model.N), ring(r2, model.N)))
    return circle + seeded_noise(2 * model.N, system.noise.kick_amplitude, SEED)


def engines(gpu: bool) -> list[tuple[str, str]]:
    """``(engine, platform)`` pairs measured; GPU platforms only where OpenMM has them."""
    names = [openmm.Platform.getPlatform(i).getName() for i in range(openmm.Platform.getNumPlatforms())]
    gpus = [("openmm", p) for p in GPU_PLATFORMS if p in names and usable(p)]
    if gpu:  # the GPU platforms beside Reference, the baseline; none if no GPU platform works
        return [("openmm", "Reference"), *gpus] if gpus else []
    return [("openmm", p) for p in CPU_PLATFORMS] + gpus + [("reference", "NumPy")]


def set_gpu_precision(platform: str, precision: str) -> None:
    """Default ``Precision`` of every later context on a GPU platform."""
    if platform in GPU_PLATFORMS:
        openmm.Platform.getPlatformByName(platform).setPropertyDefaultValue("Precision", precision)


def gpu_precision(protocol: str) -> str:
    """The CUDA/OpenCL precision a protocol runs with (:data:`GPU_PRECISION`, else double)."""
    return GPU_PRECISION.get(protocol, "double")


# ------------------------------------------------------------------ measurements
def time_force_evaluation(n: int, engine: str, platform: str, budget: float = 0.3) -> dict:
    """Median wall time of one ``energy_and_forces`` (ms), and the largest difference of its
    forces from the NumPy reference's, relative to the largest force (the platform's precision:
    ~1e-16 in double, ~1e-7 in single or mixed)."""
    set_gpu_precision(platform, "double")
    system = system_for(n, "quasistatic newton", engine, "Reference" if engine == "reference" else platform)
    positions = work_state(system)
    a2 = system.model.a2_at(WORK_STRAIN)
    calculator = make_engine(system, positions=positions)
    _, forces = calculator.energy_and_forces(positions, a2)  # also the warm-up (kernels, caches)
    exact = reference.forces(positions, system.model, a2)
    error = float(np.abs(forces - exact).max() / np.abs(exact).max())
    times: list[float] = []
    started = time.perf_counter()
    while len(times) < 3 or (time.perf_counter() - started < budget and len(times) < 200):
        t0 = time.perf_counter()
        calculator.energy_and_forces(positions + 1e-9 * len(times), a2)  # a new state each time
        times.append(time.perf_counter() - t0)
    return {"ms": 1e3 * statistics.median(times), "calls": len(times), "force_error": error}


def time_run_steps(n: int, protocol: str, engine: str, platform: str, steps: int) -> dict:
    """Mean wall time of one run step from :func:`work_state` (module docstring)."""
    set_gpu_precision(platform, gpu_precision(protocol))
    system = system_for(n, protocol, engine, "Reference" if engine == "reference" else platform)
    start = work_state(system)
    try:
        stepper = make_stepper(system, start)
        stepper.place(start, WORK_STRAIN)
        delta = system.protocol.delta
        times, work = [], []
        for k in range(steps):
            t0 = time.perf_counter()
            kick = (seeded_noise(2 * n, system.noise.kick_amplitude, SEED, draw=k + 1)
                    if stepper.takes_kicks else None)
            report = stepper.advance(WORK_STRAIN + (k + 1) * delta, kick)
            times.append(time.perf_counter() - t0)
            work.append(report.work)
    except (MdwrinkleError, ValueError, NotImplementedError) as exc:
        return {"error": f"{type(exc).__name__}: {exc}".splitlines()[0][:160]}
    described = stepper.describe()
    return {"ms": 1e3 * float(np.mean(times)), "work": float(np.mean(work)), "work_unit": stepper.work_unit,
            "delta": delta, "steps": steps,
            "engine_used": described.get("engine", "openmm"), "platform_used": described.get("platform")}


def events_of(summary: dict) -> dict:
    """First generation (strain, mode) and breakdown strain of a run summary."""
    out = {}
    for key in ("first_generation", "breakdown"):
        event = summary.get(key)
        out[key] = None if not event else {"strain": event.get("strain"),
                                           "mode": event.get("growing_mode", event.get("mode"))}
    return out


def agreement(settings: Settings, out: Path, protocols: list[str], others: tuple[str, ...] = ("CPU",)) -> dict:
    """Events of each protocol on OpenMM Reference and on each platform of ``others`` (CPU, or
    the GPU platforms with their :data:`GPU_PRECISION`) for one small system (the NumPy
    engine's are tests/test_engine.py's)."""
    from mdwrinkle.runner.shrink_run import run_shrink

    results = {}
    for protocol in [p for p in settings.agreement_protocols or PROTOCOLS if p in protocols]:
        kind = PROTOCOLS[protocol]["kind"]
        delta = settings.agreement_delta[kind]
        runs = {}
        for label in ("Reference", *others):
            set_gpu_precision(label, gpu_precision(protocol))
            system = system_for(settings.agreement_n, protocol, "openmm", label, delta=delta,
                                max_strain=settings.agreement_max_strain[kind], report_every=50,
                                trajectory_every=10_000, checkpoint_every=100_000)
            if kind == "paper_cg":  # its default breaks no symmetry after the start: no onset by 0.1
                system = system.replace(noise={"symmetry_breaking": "kick"})
            folder = out / "agreement" / f"{protocol.replace(' ', '_')}_{label}"
            t0 = time.perf_counter()
            try:
                summary = run_shrink(system, folder, overwrite=True)
                runs[label] = {**events_of(summary), "wall_s": time.perf_counter() - t0,
                               "stop": summary.get("stop_reason")}
            except MdwrinkleError as exc:
                runs[label] = {"error": str(exc).splitlines()[0][:200], "wall_s": time.perf_counter() - t0}
        results[protocol] = {"delta": delta, "runs": runs,
                             "verdict": "; ".join(verdict(runs, other) for other in others)}
    return results


def verdict(runs: dict, other: str = "CPU") -> str:
    """Whether ``other`` gives Reference's events (strain within the tolerance, the same mode)."""
    ref, cpu = runs.get("Reference", {}), runs.get(other, {})
    if "error" in ref:
        return "Reference failed"
    if "error" in cpu:
        return f"{other} fails: " + cpu["error"]
    worst = 0.0
    for key in ("first_generation", "breakdown"):
        a, b = ref.get(key), cpu.get(key)
        if (a is None) != (b is None):
            return f"{key}: only one platform has it"
        if a is None:
            continue
        worst = max(worst, abs(a["strain"] - b["strain"]))
        if key == "first_generation" and a["mode"] != b["mode"]:
            return f"{key}: mode {a['mode']} (Reference) vs {b['mode']} ({other})"
    if ref.get("first_generation") is None:
        return "no event on either platform (inconclusive)"
    prefix = "" if other == "CPU" else f"{other}: "
    return prefix + ("agree" if worst <= EVENT_STRAIN_TOLERANCE else "DISAGREE") + f" (|d strain| = {worst:.2g})"


# ------------------------------------------------------------------ before / after
WHOLE_RUN_DRIVER = """
import json, sys, time
from mdwrinkle.config.schema import load_system
from mdwrinkle.runner.shrink_run import run_shrink
system = load_system(sys.argv[1])
t0 = time.perf_counter()
summary = run_shrink(system, sys.argv[2], overwrite=True)
wall = time.perf_counter() - t0
first = summary.get("first_generation") or {}
print(json.dumps({"wall_s": wall, "first_generation": first.get("strain"),
                  "steps": summary.get("steps", summary.get("steps_done"))}))
"""


def whole_run_toml(protocol: str, n: int) -> str:
    """A system file every tree reads: the default model under ``protocol``, to past the
    first generation (explicit keys only, no key newer than the oldest tree)."""
    keys = dict(PROTOCOLS[protocol])
    finite = keys["kind"] == "finite_rate"
    keys.update(delta=5e-4 if finite else 2e-4, max_strain=0.14 if finite else 0.095, platform="Reference",
                report_every=10, trajectory_every=1000, checkpoint_every=100_000)
    model = {"N": n, "R0": 15.0 * n / 200, "a3": 0.3, "J": 0.01, "V1": 50.0, "V2": 2.0, "V3": 1.0,
             "bending": "bond"}
    noise = {"amplitude": 1e-6, "temperature": 1.6667e-16, "seed": 0}
    return "".join(f"[{name}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in section.items())
                   for name, section in (("model", model), ("protocol", keys), ("noise", noise)))


def compare_trees(trees: dict[str, tuple[Path, tuple[str, ...]]], n: int, timeout: int,
                  protocols: list[str]) -> dict:
    """Whole-run wall time of each protocol in each tree (module docstring)."""
    results: dict[str, dict] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for protocol in protocols:
            path = Path(scratch) / f"{protocol.replace(' ', '_')}.toml"
            path.write_text(whole_run_toml(protocol, n))
            results[protocol] = {}
            for name, (tree, kinds) in trees.items():
                if kinds and PROTOCOLS[protocol]["kind"] not in kinds:
                    results[protocol][name] = {"error": "not run in this tree"}
                    continue
                env = {**os.environ, "PYTHONPATH": str(tree)}
                folder = Path(scratch) / f"{name}_{path.stem}"
                try:
                    # in the scratch folder: the working directory comes first on sys.path, and
                    # the tree on PYTHONPATH must be the package that runs
                    done = subprocess.run([sys.executable, "-c", WHOLE_RUN_DRIVER, str(path), str(folder)],
                                          capture_output=True, text=True, timeout=timeout, env=env,
                                          cwd=scratch)
                except subprocess.TimeoutExpired:
                    results[protocol][name] = {"error": f"over {timeout} s"}
                    continue
                if done.returncode != 0:
                    last = (done.stderr.strip().splitlines() or ["?"])[-1]
                    results[protocol][name] = {"error": last[:160]}
                else:
                    results[protocol][name] = json.loads(done.stdout.strip().splitlines()[-1])
                print(f"whole run, {protocol}, {name}: {results[protocol][name]}", flush=True)
    return results


# ------------------------------------------------------------------ tables
def cell(result: dict) -> str:
    if "error" in result:
        return f"fails ({result['error'][:70]})"
    return f"{result['ms']:.3g} ms ({result['work']:.3g} {short_unit(result['work_unit'])})"


def short_unit(unit: str) -> str:
    return {"minimizer calls": "calls", "time steps": "dt", "CG iterations": "its"}.get(unit, unit)


def label(engine: str, platform: str) -> str:
    return f"OpenMM {platform}" if engine == "openmm" else "NumPy reference"


def markdown(results: dict) -> str:
    """The report: force evaluations, run steps, events per platform, whole runs per tree."""
    pairs = [tuple(p) for p in results["engines"]]
    names = [label(*p) for p in pairs]
    lines = [f"# Engines and platforms per protocol ({results['mode']})", "",
             f"Load: `{results['uptime']}`; {results['cpus']} CPUs; OpenMM {results['openmm']}."]
    if results["forces"]:
        lines += ["", "## One force evaluation (`energy_and_forces`, median; in brackets the largest force "
                  "difference from the NumPy reference's, relative to the largest force)", ""]
        lines += markdown_table(["N", *names], [
            [f"{int(n):,}", *(f"{row[k]['ms']:.3g} ms ({row[k]['force_error']:.1g})" for k in names)]
            for n, row in results["forces"].items()])
    if results["steps"]:
        lines += ["", "## One run step (`Stepper.advance` by the protocol's default delta, from the circle "
                  f"at s = {WORK_STRAIN}, each step kicked where the protocol takes kicks; mean of the timed "
                  "steps; work per step in brackets)", ""]
        rows = []
        for protocol, by_n in results["steps"].items():
            for n, row in by_n.items():
                timed = {k: v["ms"] for k, v in row.items() if "ms" in v}
                rows.append([protocol, f"{int(n):,}", *(cell(row[k]) for k in names),
                             min(timed, key=timed.get) if timed else "-"])
        lines += markdown_table(["protocol", "N", *names, "fastest"], rows)
    if results.get("agreement"):
        compared = ["Reference", *results["agreement_platforms"]]
        lines += ["", f"## Events on OpenMM {' vs '.join(compared)} (N = {results['agreement_n']}; "
                  f"strain within {EVENT_STRAIN_TOLERANCE:g}, same mode)", ""]
        lines += markdown_table(["protocol", "delta", *compared, "verdict"], [
            [protocol, f"{row['delta']:g}", *(event_cell(row["runs"].get(k, {})) for k in compared),
             row["verdict"]] for protocol, row in results["agreement"].items()])
    if results.get("trees"):
        trees = list(next(iter(results["trees"].values())))
        lines += ["", f"## Whole runs per tree (run_shrink, N = {results['whole_run_n']}, Reference)", ""]
        lines += markdown_table(["protocol", *trees], [
            [protocol, *(tree_cell(r) for r in row.values())] for protocol, row in results["trees"].items()])
    return "\n".join(lines) + "\n"


def tree_cell(run: dict) -> str:
    """A whole run's wall time and first generation (``-`` where the tree did not run it)."""
    if run.get("error") == "not run in this tree":
        return "-"
    if "error" in run:
        return f"fails ({run['error'][:60]})"
    first = run["first_generation"]
    return f"{run['wall_s']:.3g} s (s1 = {'none' if first is None else format(first, '.5g')})"


def event_cell(run: dict) -> str:
    if not run:
        return "-"
    if "error" in run:
        return f"fails: {run['error'][:80]}"
    first, last = run.get("first_generation"), run.get("breakdown")
    text = "none" if first is None else f"s1 = {first['strain']:.5g}, n = {first['mode']}"
    if last:
        text += f"; breakdown {last['strain']:.5g}"
    return text + f" ({run['wall_s']:.2g} s)"


# ------------------------------------------------------------------ main
def parse(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument("--quick", action="store_true", help="N = 200, 2000 (minutes)")
    mode.add_argument("--tiny", action="store_true", help="N = 24, seconds; for the tests only")
    parser.add_argument("--gpu", action="store_true",
                        help="CUDA/OpenCL only (double precision; mixed for the dynamics); exits 0 without one")
    parser.add_argument("--sizes", type=int, nargs="+", help="N per chain (default: the mode's)")
    parser.add_argument("--protocols", nargs="+", choices=list(PROTOCOLS), help="default: all")
    parser.add_argument("--no-agreement", action="store_true", help="skip the Reference/CPU event runs")
    parser.add_argument("--no-tables", action="store_true",
                        help="skip the force and step tables (e.g. with --trees alone)")
    parser.add_argument("--trees", nargs="+", default=[], metavar="NAME=DIR",
                        help="also time whole runs of each protocol with PYTHONPATH=DIR per tree")
    parser.add_argument("--tree-timeout", type=int, default=900, help="seconds per whole run")
    parser.add_argument("--out", type=Path, default=OUTPUT)
    parser.add_argument("--workers", type=int, default=1, help="accepted for the test harness; serial")
    return parser.parse_args(argv)


def main(argv=None) -> int:
    args = parse(argv)
    settings = TINY if args.tiny else QUICK if args.quick else FULL
    mode = "tiny" if args.tiny else "quick" if args.quick else "full"
    pairs = engines(args.gpu)
    if args.gpu and not pairs:
        print("no CUDA or OpenCL platform with a device here: GPU benchmark skipped")
        return 0
    sizes = () if args.no_tables else tuple(args.sizes or settings.sizes)
    protocols = args.protocols or list(PROTOCOLS)
    results = {"mode": mode + (" gpu" if args.gpu else ""), "uptime": uptime(), "cpus": os.cpu_count(),
               "openmm": openmm.__version__, "engines": pairs, "forces": {}, "steps": {}}
    for n in sizes:
        results["forces"][n] = {label(*p): time_force_evaluation(n, *p) for p in pairs}
        print(f"N = {n}: force evaluation " + ", ".join(
            f"{k} {v['ms']:.3g} ms" for k, v in results["forces"][n].items()), flush=True)
    for protocol in protocols if sizes else ():
        results["steps"][protocol] = {}
        for n in sizes:
            row = {label(*p): (time_run_steps(n, protocol, *p, settings.steps.get(n, 2))
                               if n <= settings.max_n.get((protocol, label(*p)), n) else
                               {"error": f"not timed above N = {settings.max_n[(protocol, label(*p))]}"})
                   for p in pairs}
            results["steps"][protocol][n] = row
            print(f"{protocol}, N = {n}: " + "; ".join(f"{k} {cell(v)}" for k, v in row.items()), flush=True)
    args.out.mkdir(parents=True, exist_ok=True)
    if not args.no_agreement:
        others = tuple(p for _, p in pairs if p in GPU_PLATFORMS) if args.gpu else ("CPU",)
        results["agreement_n"], results["agreement_platforms"] = settings.agreement_n, others
        results["agreement"] = agreement(settings, args.out / "platforms_runs", protocols, others)
    if args.trees:
        results["whole_run_n"] = settings.whole_run_n
        results["trees"] = compare_trees(dict(parse_tree(item) for item in args.trees),
                                         settings.whole_run_n, args.tree_timeout, protocols)
    results["uptime_after"] = uptime()
    name = "platforms_gpu" if args.gpu else "platforms"
    text = markdown(results) + f"\nLoad after: `{results['uptime_after']}`\n"
    (args.out / f"{name}.md").write_text(text)
    (args.out / f"{name}.json").write_text(json.dumps(results, indent=1, default=str))
    print(text)
    return 0


def parse_tree(item: str) -> tuple[str, tuple[Path, tuple[str, ...]]]:
    """``NAME=DIR[@KIND,...]`` -> ``(NAME, (DIR, KINDS))``."""
    name, _, rest = item.partition("=")
    folder, _, kinds = rest.partition("@")
    if not name or not folder or not (Path(folder) / "mdwrinkle").is_dir():
        raise SystemExit(f"--trees: {item!r} is not NAME=DIR[@KIND,...] with DIR holding mdwrinkle/")
    return name, (Path(folder).resolve(), tuple(k for k in kinds.split(",") if k))


if __name__ == "__main__":
    sys.exit(main())

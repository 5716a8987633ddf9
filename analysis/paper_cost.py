"""Cost of the paper's protocol (delta = 1e-5) and of a full Fig. 5 sweep.

Measured on the literal Fig. 5 system (systems/fig5.toml: N = 200, J = 0.5,
"neighbor", V = 50, 2, 30) with the protocol of the sweeps
(``readings.QUICK_PROTOCOL``, platform Reference) at delta = 1e-5.  "run" is
``ShrinkRun.run`` (mdwrinkle.runner.shrink_run): the relaxer's starting guesses, OpenMM
L-BFGS where they are not converged, the kicks, events and observables.

1. **run from s = 0**: a few hundred steps from the stress-free start.
2. **run just below the onset**: the same, started at step
   ``k0 = floor(s_c / delta) - steps - margin`` from the closed-form circular
   equilibrium (:func:`mdwrinkle.theory.stability.circular_equilibrium`, two regular
   N-gons) plus one symmetry-breaking kick (``noise.kick_amplitude``, seeded
   with draw k0) relaxed to the tolerance (untimed), as a continuous run
   carries; the relaxer's history is set to the circle's shrink response.
   It ends just before the linear onset s_c.
3. **run after the onset** (if analysis/output/ holds it): from the
   first-generation state (zigzag, s = 0.081) of the delta = 5e-4 run of
   ``defects_vs_delta.py --quick`` (literal, J = 0.5), continued at
   delta = 1e-5 (history: none; the first generation counts as fired).
4. **Conjugate gradients** (:func:`mdwrinkle.model.reference.conjugate_gradient`,
   the paper's minimizer, NumPy forces) for a few steps from the starts of
   (1) and (2), with the run's RMS-force tolerance
   (:func:`mdwrinkle.protocols.quasistatic.stepper.automatic_tolerance`) and the extrapolated
   guess ``2 x_k - x_{k-1}``, plus one step with a kick (the run kicks
   every ``kick_every`` steps).

From the seconds per step the cost of a full Fig. 5 sweep (``fig5.py``
without ``--quick``: 13 J values for each of "literal" and
"bond_stiff_soft", delta = 1e-5, up to breakdown) is extrapolated from the
quick sweep's table (analysis/output/fig5_table.csv; defaults without it):
per J, ``s_c / delta`` steps at the circular rate (mean seconds per step of
(1) and (2)), the median lag ``first onset - s_c`` of that reading at the
circular rate too, and the median ``breakdown - first onset`` at the
post-onset rate of (3) (the circular rate if (3) is missing).  CG is costed
at its circular rate only (not measured after the onset).

Usage::

    .venv/bin/python -m analysis.paper_cost --quick   # 500 + 500 + 300 run steps, 20 + 20 CG steps
    .venv/bin/python -m analysis.paper_cost           # 2000 + 2000 + 1000 run steps, 100 + 100 CG steps

Writes analysis/output/paper_cost.txt (the printed tables).  Timings are wall
clock on whatever else the machine is running.
"""

from __future__ import annotations

import csv
import math
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from analysis.lib import common, readings
from mdwrinkle import sweep
from mdwrinkle.model.geometry import initial_positions, ring, seeded_noise, split_chains
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.runner.shrink_run import ShrinkRun, kick_every
from mdwrinkle.protocols.quasistatic.stepper import automatic_tolerance
from mdwrinkle.model.reference import conjugate_gradient
from mdwrinkle.detect.spectra import dominant_mode
from mdwrinkle.theory.stability import circular_equilibrium, linear_onset

#: Strain steps left between the end of the near-onset run and s_c.
ONSET_MARGIN_STEPS = 20

#: J values of a full Fig. 5 sweep (fig5.py without --quick) and its readings.
FULL_J = [float(j) for j in np.geomspace(0.01, 10, 13)]
FULL_READINGS = {"literal": 0.2, "bond_stiff_soft": 0.3}  # reading -> max_strain

#: (lag = first onset - s_c, post = breakdown - first onset) per reading when no
#: quick table is available (values of the quick sweep at delta = 5e-4).
DEFAULT_MARGINS = {"literal": (0.004, 0.004), "bond_stiff_soft": (0.002, 0.0)}

#: The sweep (of defects_vs_delta.py --quick) and the point whose first-generation
#: state starts measurement (3).
POST_ONSET_SWEEP = Path("sweeps") / "delta_literal_J0.5_quick"
POST_ONSET_DELTA = 5e-4


def post_onset_source(output: Path) -> Path | None:
    """``final_state.npz`` of the POST_ONSET_SWEEP point at POST_ONSET_DELTA, or None if not run."""
    table = output / POST_ONSET_SWEEP / "sweep.csv"
    if not table.is_file():
        return None
    for row in sweep.read_table(table):
        if row.get("protocol.delta") == POST_ONSET_DELTA and row.get("folder"):
            state = Path(row["folder"]) / "final_state.npz"
            return state if state.is_file() else None
    return None


def paper_system(variant: str = "literal", J: float = 0.5) -> SystemParameters:
    """The sweeps' system of a reading at delta = 1e-5 (``readings.base_system``)."""
    return readings.base_system(variant, protocol={"delta": readings.PAPER_DELTA, "max_strain": 0.2},
                              model={"J": J})


def circle(system: SystemParameters, strain: float) -> np.ndarray:
    """Positions of the circular equilibrium at ``strain`` (outer ring, then inner ring)."""
    r1, r2 = circular_equilibrium(system.model, strain)
    return np.vstack((ring(r1, system.model.N), ring(r2, system.model.N)))


def kicked_circle(system: SystemParameters, step: int) -> tuple[np.ndarray, np.ndarray]:
    """Unrelaxed start near the onset and the shrink response of one step.

    Returns
    -------
    (positions, response) : tuple of (2N, 2) arrays
        The circular equilibrium at ``step`` plus a seeded kick of RMS
        ``noise.kick_amplitude`` (draw ``step``), and ``circle(step) -
        circle(step - 1)``; relax the first, then use ``relaxed - response``
        as the previous state.
    """
    delta = system.protocol.delta
    here = circle(system, step * delta)
    kick = seeded_noise(2 * system.model.N, system.noise.kick_amplitude, system.noise.seed, draw=step)
    return here + kick, here - circle(system, (step - 1) * delta)


def place_on_circle(run: ShrinkRun, step: int) -> int:
    """Put ``run`` at ``step`` on the kicked, relaxed circle of :func:`kicked_circle`;
    returns ``step``."""
    system = run.system
    a2 = system.model.a2_at(step * system.protocol.delta)
    positions, response = kicked_circle(system, step)
    run.start_at(step, positions)  # skips the zero-strain relaxation of run()
    relaxer = run.stepper.relaxer
    relaxer.relax(a2)  # the kick's stable part relaxes, as in a run
    run.stepper.place(relaxer.current, step * system.protocol.delta, relaxer.current - response)
    return step


def place_after_onset(run: ShrinkRun, final_state: Path) -> int:
    """Put ``run`` at the first-generation state saved in ``final_state`` (a run's
    final_state.npz); returns the step (strain / delta, rounded)."""
    with np.load(final_state) as data:
        positions, a2 = data["first_generation_positions"], float(data["first_generation_a2"])
    model, delta = run.system.model, run.system.protocol.delta
    strain = 1.0 - a2 / model.a2_0
    step = int(round(strain / delta))
    mode = dominant_mode(split_chains(positions)[0])[0].mode
    run.start_at(step, positions, events={"first_generation": ({"mode": int(mode), "a2": a2}, positions)})
    return step


def time_run(system: SystemParameters, steps: int, place=None) -> dict:
    """Seconds of ``steps`` shrink steps of a :class:`ShrinkRun`.

    Parameters
    ----------
    system : SystemParameters
    steps : int
        Steps timed (the call ``run(max_steps=steps)``, set-up excluded).
    place : callable or None
        None: the ordinary run from the stress-free start.  Otherwise
        ``place(run)`` puts the fresh run where the timing starts (untimed)
        and returns the step it is at.

    Returns
    -------
    dict
        ``seconds``, ``steps`` (done: fewer if the run ended), ``steps_per_s``,
        ``setup_s``, ``strain`` (at the end), ``first_generation`` and
        ``breakdown`` (event strains or None), ``minimizer_calls`` (mean
        L-BFGS calls per step over the recorded steps, every ``report_every``;
        0 where the relaxer's starting guess was converged).
    """
    folder = Path(tempfile.mkdtemp(prefix="paper_cost_"))
    try:
        t0 = time.perf_counter()
        run = ShrinkRun(system, folder, overwrite=True)
        start_step = 0 if place is None else place(run)
        setup = time.perf_counter() - t0
        t0 = time.perf_counter()
        summary = run.run(max_steps=steps)
        seconds = time.perf_counter() - t0
        with (folder / "observables.csv").open() as handle:
            body = (line for line in handle if not line.startswith("#"))  # 2nd header line
            calls = [int(row["work"]) for row in csv.DictReader(body)
                     if int(row["step"]) > start_step]
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    done = summary["steps"] - start_step

    def strain(name):
        event = summary.get(name)
        return None if event is None else event["strain"]

    return {"seconds": seconds, "steps": done, "steps_per_s": done / seconds, "setup_s": setup,
            "strain": summary["final_strain"], "first_generation": strain("first_generation"),
            "breakdown": strain("breakdown"),
            "minimizer_calls": float(np.mean(calls)) if calls else math.nan}


def time_cg(system: SystemParameters, steps: int, start_step: int = 0,
            max_seconds: float = 120.0) -> dict:
    """Seconds per shrink step of :func:`conjugate_gradient` at ``automatic_tolerance``.

    The start is the stress-free state plus the run's initial noise, relaxed
    by CG at zero strain (untimed), for ``start_step = 0``; else the kicked
    circular equilibrium of :func:`kicked_circle` at ``start_step``, relaxed
    by CG (untimed), with the circle's shrink response as history.  Each
    step sets a2, starts from ``2 x_k - x_{k-1}`` and minimizes, like
    :meth:`mdwrinkle.protocols.quasistatic.relaxation.QuasiStaticRelaxer.relax`.  ``steps`` plain
    steps are timed (fewer if ``max_seconds`` is spent), then one step with a
    symmetry-breaking kick (``noise.kick_amplitude``) added to the guess, as
    the run does every ``kick_every`` steps.

    Returns
    -------
    dict
        ``steps`` (plain steps done), ``plain_s`` (seconds per plain step),
        ``kick_s`` (seconds of the kick step), ``steps_per_s`` (effective
        rate with one kick every ``kick_every`` steps), ``iterations`` and
        ``evaluations`` (force calls) per plain step, ``kick_iterations``,
        ``converged`` (all steps), ``tolerance``.
    """
    model, delta = system.model, system.protocol.delta
    tolerance = automatic_tolerance(system)
    if start_step:
        positions, response = kicked_circle(system, start_step)
        current = conjugate_gradient(positions, model, model.a2_at(start_step * delta),
                                     tolerance=tolerance).positions
        previous = current - response
    else:
        start = initial_positions(model) + seeded_noise(2 * model.N, system.noise.amplitude,
                                                        system.noise.seed, draw=0)
        current = conjugate_gradient(start, model, model.a2_0, tolerance=tolerance).positions
        previous = current.copy()
    seconds, iterations, evaluations, converged, done = 0.0, 0, 0, True, 0
    k = start_step
    while done < steps and seconds <= max_seconds:
        k += 1
        guess = 2.0 * current - previous
        t0 = time.perf_counter()
        result = conjugate_gradient(guess, model, model.a2_at(k * delta), tolerance=tolerance)
        seconds += time.perf_counter() - t0
        previous, current = current, result.positions
        iterations += result.iterations
        evaluations += result.evaluations
        converged &= result.converged
        done += 1
    k += 1
    kick = seeded_noise(2 * model.N, system.noise.kick_amplitude, system.noise.seed, draw=k)
    t0 = time.perf_counter()
    kicked = conjugate_gradient(2.0 * current - previous + kick, model, model.a2_at(k * delta),
                                tolerance=tolerance)
    kick_s = time.perf_counter() - t0
    converged &= kicked.converged
    plain_s = seconds / done
    every = kick_every(system)
    return {"steps": done, "plain_s": plain_s, "kick_s": kick_s,
            "steps_per_s": every / ((every - 1) * plain_s + kick_s),
            "iterations": iterations / done, "evaluations": evaluations / done,
            "kick_iterations": kicked.iterations, "converged": converged, "tolerance": tolerance}


def margins() -> tuple[dict[str, tuple[float, float]], str]:
    """Median (first onset - s_c, breakdown - first onset) per reading, and their source.

    From the quick fig5 table (rows with both events), else :data:`DEFAULT_MARGINS`.
    """
    path = common.OUTPUT / "fig5_table.csv"
    found: dict[str, list[tuple[float, float]]] = {}
    if path.exists():
        with path.open() as handle:
            for row in csv.DictReader(handle):
                if row["breakdown_strain"] and row["first_strain"] and row["linear_onset_strain"]:
                    first = float(row["first_strain"])
                    found.setdefault(row["variant"], []).append(
                        (first - float(row["linear_onset_strain"]), float(row["breakdown_strain"]) - first))
    if not all(k in found for k in FULL_READINGS):
        return dict(DEFAULT_MARGINS), "defaults"
    return ({k: (float(np.median([a for a, _ in v])), float(np.median([b for _, b in v])))
             for k, v in found.items() if k in FULL_READINGS}, "quick fig5_table.csv")


def full_sweep_steps(margin: dict[str, tuple[float, float]]) -> dict[str, tuple[int, int]]:
    """(circular steps, post-onset steps) at delta = 1e-5 of a full Fig. 5 sweep, per reading."""
    steps = {}
    for variant, max_strain in FULL_READINGS.items():
        lag, post = margin[variant]
        circular = after = 0
        for J in FULL_J:
            s_c = linear_onset(paper_system(variant, J).model, max_strain=max_strain).onset_strain
            onset = max_strain if s_c is None else min(max_strain, s_c + lag)
            end = min(max_strain, onset + post)
            circular += int(math.ceil(onset / readings.PAPER_DELTA))
            after += int(math.ceil((end - onset) / readings.PAPER_DELTA))
        steps[variant] = (circular, after)
    return steps


def main(argv=None) -> int:
    p = common.AnalysisParser(description=__doc__.splitlines()[0], figures=False)
    p.add_argument("--quick", action="store_true",
                   help="500 + 500 + 300 run steps and 20 + 20 CG steps (under a minute)")
    args = p.parse_args(argv)
    started = time.perf_counter()
    run_steps, post_steps, cg_steps = (500, 300, 20) if args.quick else (2000, 1000, 100)
    lines: list[str] = []

    def out(line: str = "") -> None:
        print(line, flush=True)
        lines.append(line)

    system = paper_system()
    delta = system.protocol.delta
    s_c = linear_onset(system.model, max_strain=system.protocol.max_strain).onset_strain
    k0 = int(math.floor(s_c / delta)) - run_steps - ONSET_MARGIN_STEPS
    m = system.model
    out(f"system: literal Fig. 5 (N = {m.N}, J = {m.J:g}, {m.bending}, V = {m.V1:g}/{m.V2:g}/{m.V3:g}), "
        f"delta = {delta:g}, platform {system.protocol.platform}, "
        f"RMS-force tolerance {automatic_tolerance(system):.3g}, linear s_c = {s_c:.5f}; "
        f"{os.cpu_count()} cores, load {os.getloadavg()[0]:.1f} at start")
    out()
    out(f"{'what':<22} {'start':<26} {'steps':>6} {'seconds':>8} {'steps/s':>8}  notes")
    circle_label = f"kicked circle, s = {k0 * delta:.4f}"
    runs = []
    for label, place in (("s = 0", None), (circle_label, lambda run: place_on_circle(run, k0))):
        r = time_run(system, run_steps, place)
        runs.append(r)
        out(f"{'run (relaxer, L-BFGS)':<22} {label:<26} {r['steps']:>6} {r['seconds']:>8.2f} "
            f"{r['steps_per_s']:>8.1f}  ends at s = {r['strain']:.4f}, first generation "
            f"{r['first_generation']}; {r['minimizer_calls']:.2f} minimizer calls per recorded step")
    source = post_onset_source(common.OUTPUT)
    post = None
    if source is not None:
        post = time_run(system, post_steps, lambda run: place_after_onset(run, source))
        out(f"{'run (relaxer, L-BFGS)':<22} {'zigzag after onset':<26} {post['steps']:>6} "
            f"{post['seconds']:>8.2f} {post['steps_per_s']:>8.1f}  from {POST_ONSET_SWEEP}'s first "
            f"generation to s = {post['strain']:.4f} (breakdown {post['breakdown']}); "
            f"{post['minimizer_calls']:.2f} minimizer calls per recorded step")
    else:
        out(f"{'run (relaxer, L-BFGS)':<22} {'zigzag after onset':<26} not measured: run "
            "defects_vs_delta.py --quick first")
    cg = []
    for label, k in (("s = 0", 0), (circle_label, k0)):
        r = time_cg(system, cg_steps, k)
        cg.append(r)
        out(f"{'CG (reference, NumPy)':<22} {label:<26} {r['steps']:>6} {r['plain_s'] * r['steps']:>8.2f} "
            f"{r['steps_per_s']:>8.1f}  {1e3 * r['plain_s']:.1f} ms/step ({r['iterations']:.1f} iterations, "
            f"{r['evaluations']:.0f} force calls); kick step {1e3 * r['kick_s']:.0f} ms "
            f"({r['kick_iterations']} it.); converged: {r['converged']}")
    out()
    margin, margin_source = margins()
    steps = full_sweep_steps(margin)
    # mean seconds per step of the two circular starts
    run_s = float(np.mean([1.0 / r["steps_per_s"] for r in runs]))
    post_s = run_s if post is None else 1.0 / post["steps_per_s"]
    cg_s = float(np.mean([1.0 / r["steps_per_s"] for r in cg]))
    margin_text = ", ".join(f"{k}: lag {a:.4f}, post {b:.4f}" for k, (a, b) in margin.items())
    out(f"full Fig. 5 sweep at delta = 1e-5: 13 J values ({FULL_J[0]:g} .. {FULL_J[-1]:g}) per reading, "
        f"each to linear s_c + lag (circular) + post (after onset); medians of {margin_source} "
        f"({margin_text})")
    out(f"{'reading':<16} {'circular':>9} {'after':>7} {'run h (1 core)':>15} {'CG h (1 core)':>14}")
    total_run = total_cg = 0.0
    for variant, (circular, after) in steps.items():
        hours_run = (circular * run_s + after * post_s) / 3600
        hours_cg = (circular + after) * cg_s / 3600
        total_run += hours_run
        total_cg += hours_cg
        out(f"{variant:<16} {circular:>9} {after:>7} {hours_run:>15.2f} {hours_cg:>14.2f}")
    out(f"{'both':<16} {'':>9} {'':>7} {total_run:>15.2f} {total_cg:>14.2f}   "
        f"(on 2 workers: run {total_run / 2:.2f} h, CG {total_cg / 2:.2f} h)")
    out(f"rates: run {1 / run_s:.0f} steps/s on the circle (mean s/step of the two starts), "
        f"{1 / post_s:.1f} steps/s after the onset{'' if post else ' (circular rate: not measured)'}; "
        f"CG {1 / cg_s:.0f} steps/s (circle only, minimizer only, one kick step every "
        f"{kick_every(system)}); measured on the literal system, applied to both readings")
    out(f"analysis.paper_cost ({'quick' if args.quick else 'full'} mode) took {time.perf_counter() - started:.1f} s")
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    path = common.OUTPUT / "paper_cost.txt"
    path.write_text("\n".join(lines) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Fig. 5 with the chains kept apart: the map over J of paper_cg + the excluded volume, and the long wave.

Every run carries ``[model.extra.excluded_volume]`` (WCA between the chains,
mdwrinkle.model.terms.excluded_volume) on the NumPy reference engine
(``protocol.engine = "reference"``, the closed-form line energy of every term).
The same readings as :mod:`analysis.fig5_paper_cg` (its :func:`~analysis.fig5_paper_cg.reading`:
s_c, n_c, the first generation s1, n1 and its band centroid c1, the prominence
detector's events), plus what the term changes:

* the **long wave's onset**, read from the trajectory frames after s1 with
  :func:`mdwrinkle.detect.long_wave.classify`: the first frame whose largest shape
  peak at ``n2 <= (1 - mode_gap) n1`` (n1: the lowest mode of the first
  generation's band) is the dominant shape mode and has an amplitude above
  ``onset_fraction a3`` (the amplitude rule, 0.003); at that frame s2, n2, the
  participation ratio PR of the outer chain's shape, the verdict (``2nd`` at
  PR >= 0.4, ``fold`` below) and ``ratio``: the long wave's peak power over the
  first generation's peak power at its onset (the inset's comparison, ~1e7 in the
  paper); and ``s_ext``, ``n_ext``: the first such frame whose long wave is extended
  (PR >= 0.4);
* the **state at the end** (``final_state.npz``): its dominant mode, amplitude,
  PR and verdict, whether the chains cross (:func:`mdwrinkle.detect.events.broken`;
  ``crossed``: also whether the run saw a breakdown), and the residual RMS force of
  Eq. (sim) + the term there (for the finite rate: the force the dynamics still feels);
  its verdict is ``-`` where the first generation (or a shorter mode) still dominates;
* the **minimum under it**: Newton + the term from the end state to RMS 1e-8 (mode, PR,
  verdict, converged, crossed, and the Hessian's lowest and fourth eigenvalues: three
  rigid motions ~ 0, so a minimum has ``lam1 ~ 0 < lam4``).

Three protocols, so that the protocol's role is measured: the paper's CG
(``paper_cg``, systems/paper_cg.toml), quasi-static Newton (``quasistatic``,
exact minimization with the term's Hessian) and the finite rate (``finite_rate``,
rate 2e-4), each with the term; and the inset's finite-mode reading
(systems/fig5_inset_finite_mode.toml: N = 600, J = 0.5, V = 50, 50, 3) under paper_cg.
Each run stops at ``max_strain = factor s_c(J)`` (the protocol's factor in
:data:`STOP_FACTOR`: the CG's first generation comes at 1.10-1.17 s_c, the
finite rate's at 1.25-2.9 s_c).  Power laws s1 ~ J^a and s2 ~ J^b per protocol
(:func:`analysis.lib.fits.fit_power`, least squares in log-log, its standard error).

    .venv/bin/python -m analysis.fig5_paper_cg_contact --tiny              # seconds (the tests)
    nice -n 10 .venv/bin/python -m analysis.fig5_paper_cg_contact --quick --workers 1
    nice -n 10 .venv/bin/python -m analysis.fig5_paper_cg_contact --quick --only paper_cg,finite_rate
    nice -n 10 .venv/bin/python -m analysis.fig5_paper_cg_contact --workers 2   # delta 1e-5 (hours)

--quick: paper_cg at delta 1e-4 (7 J, N = 200, and the inset), quasi-static Newton at
delta 2e-4 (J = 0.002, 0.005, 0.01, 0.02: :data:`QS_QUICK_J`; at 1e-3 Newton does not
converge at the jump, J = 0.005, s = 0.064) and the finite rate at 2e-4 (3 J).  Full: paper_cg at the issue's
delta 1e-5, ftol 1e-10 (7 J and the inset), Newton at 1e-4, the same finite rate.
Writes OUTPUT/fig5_paper_cg_contact.txt (``--out``, default analysis/output/).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from analysis.fig5_paper_cg import PROMINENCE, fmt, reading
from analysis.lib import common, fits, paths
from mdwrinkle.config.schema import load_system
from mdwrinkle.detect import long_wave
from mdwrinkle.detect.events import broken
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE, ChainSpectrum
from mdwrinkle.model.engine import ReferenceEngine
from mdwrinkle.model.hessian import RingHessian
from mdwrinkle.protocols.quasistatic.newton import NewtonMinimizer
from mdwrinkle.runner.results import load_run
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.theory.stability import linear_onset

#: Newton's and the finite rate's first generation is no tiny peak: the amplitude rule (0.01 a3) reads it.
AMPLITUDE = {"detector": "amplitude"}

#: The term, with its defaults (epsilon 1, sigma 0.15, window 3).
TERM = {"extra": {"excluded_volume": {}}}

#: max_strain = STOP_FACTOR[kind] * s_c(J): past the collapse and the long wave's onset.
STOP_FACTOR = {"paper_cg": 1.3, "quasistatic": 1.25, "finite_rate": 2.2}

#: The J of the map (paper_cg) and of the other protocols' maps.
MAP_J = [0.002, 0.005, 0.01, 0.02, 0.035, 0.05, 0.1]
PROTOCOL_J = [0.005, 0.02, 0.05]
#: Quasi-static Newton with the term: --quick maps the J whose runs finish (67 s of runs on 2
#: shared cores); at J = 0.035 Newton does not converge at s = 0.1828 (20 000 iterations, with or
#: without the safe step), and at J = 0.05, 0.1 opposite sides of the ring meet, out of the
#: term's window (analysis/REPORT.md, "Quasi-static Newton with the term over J").
QS_QUICK_J = [0.002, 0.005, 0.01, 0.02]


@dataclass(frozen=True)
class Setup:
    """One sweep: its name, base system and points (dotted keys -> values)."""

    name: str
    base: object
    points: list


def stop_at(model, kind: str) -> float:
    """``max_strain`` of a run of ``model`` under protocol ``kind`` (:data:`STOP_FACTOR`)."""
    onset = linear_onset(model, 0.9).onset_strain
    if onset is None:
        raise ValueError(f"model.J = {model.J}: no linear onset below s = 0.9; accepted: a J with one")
    return round(min(0.95, STOP_FACTOR[kind] * onset), 4)


def points(base, js, kind: str, extra: dict) -> list[dict]:
    return [{"model.J": j, **extra,
             "protocol.max_strain": stop_at(base.replace(model={"J": j}).model, kind)} for j in js]


def setups(args) -> list[Setup]:
    """The sweeps of this mode (module docstring)."""
    paper = load_system(paths.ROOT / "systems" / "paper_cg.toml").replace(
        model=TERM, protocol={"engine": "reference"}, events=PROMINENCE)
    qs = paper.replace(protocol={"kind": "quasistatic"}, events=AMPLITUDE)
    rate = paper.replace(protocol={"kind": "finite_rate", "delta": 0.0, "rate": 2e-4,
                                   "report_every": 4, "trajectory_every": 1}, events=AMPLITUDE)
    inset = load_system(paths.ROOT / "systems" / "fig5_inset_finite_mode.toml").replace(
        model=TERM, protocol={"kind": "paper_cg", "engine": "reference", "report_every": 100,
                              "checkpoint_every": 2000},
        noise={"symmetry_breaking": "auto"}, events=PROMINENCE)
    if args.tiny:  # N = 48 (the verdict's tiny ring): s1 at 0.087, the collapse at 0.090, lobes by 0.092
        small = paper.replace(model={"N": 48, "R0": 4.0}, events={"rise_interval": 1e-3}, protocol={
            "delta": 2e-4, "report_every": 5, "trajectory_every": 1, "checkpoint_every": 1000})
        return [Setup("paper_cg", small, [{"model.J": 0.005, "protocol.max_strain": 0.094}])]
    quick = args.quick
    d_cg, frames = (1e-4, 2) if quick else (1e-5, 20)
    d_qs, qs_j = (2e-4, QS_QUICK_J) if quick else (1e-4, PROTOCOL_J)  # 1e-3: Newton fails at the jump
    cg = paper.replace(protocol={"delta": d_cg, "trajectory_every": frames})
    return [Setup("paper_cg", cg, points(cg, MAP_J, "paper_cg", {})),
            Setup("quasistatic", qs.replace(protocol={"delta": d_qs, "trajectory_every": 1,
                                                      "report_every": 1}),
                  points(qs, qs_j, "quasistatic", {})),
            Setup("finite_rate", rate, points(rate, PROTOCOL_J, "finite_rate", {})),
            Setup("inset", inset.replace(protocol={"delta": d_cg, "trajectory_every": frames}),
                  points(inset, [inset.model.J], "paper_cg", {}))]


def dominant_long_wave(outer: np.ndarray, first_mode: int | None,
                       mode_gap: float = 0.2) -> long_wave.LongWave | None:
    """:func:`mdwrinkle.detect.long_wave.classify`'s long wave of ``outer`` if its peak is the
    dominant shape mode (else the first generation, or something shorter, still dominates: None)."""
    wave = None if first_mode is None else long_wave.classify(outer, first_mode, mode_gap)
    return wave if wave is not None and wave.mode == ChainSpectrum(outer).dominant.mode else None


def first_generation_power(folder: Path, n: int) -> float | None:
    """The first generation's largest shape power at its onset (final_state.npz keeps its state)."""
    state = load_run(folder).final_state
    if "first_generation_positions" not in state:
        return None
    return float(np.max(ChainSpectrum(np.asarray(state["first_generation_positions"])[:n]).power[
        FIRST_SHAPE_MODE:]))


def long_wave_onset(folder: Path, summary: RunSummary) -> dict:
    """The first trajectory frame after s1 that carries a long wave (module docstring), and the
    first at or after it whose long wave is extended (``s_ext``, ``n_ext``: PR >= 0.4)."""
    first = summary.events.get("first_generation")
    none = {"s2": None, "n2": None, "pr2": None, "kind2": None, "ratio2": None, "s_ext": None, "n_ext": None}
    if first is None:
        return none
    p = summary.parameters
    n, low = p["model"]["N"], int(first.get("band_lowest_mode", first["mode"]))
    threshold = p["events"]["onset_fraction"] * p["model"]["a3"]
    run = load_run(folder)
    xyz, strains = run.trajectory.xyz, run.frame_strain
    onset = None
    for outer, strain in zip(xyz[:, :n, :2].astype(float), strains):
        if strain <= first["strain"]:
            continue
        wave = dominant_long_wave(outer, low, p["events"]["mode_gap"])
        if wave is None or wave.amplitude <= threshold:
            continue
        if onset is None:
            base = first_generation_power(folder, n)
            power = float(ChainSpectrum(outer).power[wave.mode])
            onset = {"s2": float(strain), "n2": wave.mode, "pr2": wave.participation_ratio,
                     "kind2": wave.kind, "ratio2": None if not base else power / base}
        if wave.kind == long_wave.SECOND_GENERATION:
            return {**onset, "s_ext": float(strain), "n_ext": wave.mode}
    return none if onset is None else {**onset, "s_ext": None, "n_ext": None}


#: Newton's RMS force when it relaxes a run's final state (that of analysis/paper_cg_contact_verdict.py).
NEWTON_TOLERANCE = 1e-8

#: Newton's iterations there: a CG state far from its minimum needs a few thousand.
NEWTON_ITERATIONS = 20000


def relaxed(model, x: np.ndarray, a2: float, first_mode: int | None, mode_gap: float) -> dict:
    """Newton + the term from ``x`` at ``a2``: the minimum the run's final state lies above
    (its mode, PR, verdict, convergence, and the Hessian's lowest and fourth eigenvalues:
    three rigid motions ~ 0, so a minimum has ``lam1 ~ 0 < lam4``)."""
    engine = ReferenceEngine(model)
    newton = NewtonMinimizer(model, NEWTON_ITERATIONS, engine=engine).minimize(x, a2, NEWTON_TOLERANCE)
    y = newton.positions
    outer = y[:model.N]
    wave = dominant_long_wave(outer, first_mode, mode_gap)
    values = np.linalg.eigvalsh(RingHessian(model).matrix(y, a2).toarray())
    return {"newton_mode": int(ChainSpectrum(outer).dominant.mode), "newton_pr": long_wave.participation_ratio(outer),
            "newton_kind": None if wave is None else wave.kind, "newton_converged": bool(newton.converged),
            "newton_cross": "yes" if broken(y) else "no", "lam1": float(values[0]), "lam4": float(values[3])}


def end_state(folder: Path, summary: RunSummary, first_mode: int | None) -> dict:
    """The final state: dominant mode, amplitude, PR, verdict, crossing, residual force, and
    the minimum Newton relaxes it to (:func:`relaxed`)."""
    run = load_run(folder)
    model = run.system.model
    x, a2 = np.asarray(run.final_state["positions"], float), float(run.final_state["a2"])
    outer = x[:model.N]
    peak = ChainSpectrum(outer).dominant
    gap = summary.parameters["events"]["mode_gap"]
    wave = dominant_long_wave(outer, first_mode, gap)
    forces = ReferenceEngine(model).forces(x, a2)
    crossing = broken(x)
    seen = summary.events.get("breakdown")
    return {"s_end": float(run.final_state["strain"]), "n_end": int(peak.mode), "amp_end": float(peak.amplitude),
            "pr_end": long_wave.participation_ratio(outer),
            "kind_end": None if wave is None else wave.kind,
            "crossed": "yes" if crossing or seen else "no",
            "rms_end": float(np.sqrt(np.mean(np.sum(forces ** 2, axis=1)))),
            **relaxed(model, x, a2, first_mode, gap)}


def contact_reading(setup: str, row: dict) -> dict:
    """One run's row: :func:`analysis.fig5_paper_cg.reading` + the long wave + the end state."""
    r = reading(row)
    folder = Path(row["folder"])
    summary = RunSummary.read(folder)
    first = summary.events.get("first_generation")
    low = None if first is None else int(first.get("band_lowest_mode", first["mode"]))
    return {**r, "setup": setup, "protocol": summary.parameters["protocol"]["kind"], "n1_low": low,
            **long_wave_onset(folder, summary), **end_state(folder, summary, low)}


VERDICT = {"second_generation": "2nd", "fold": "fold", None: "-"}

TABLE_HEADER = ("setup       J      N    delta   s_c    n_c s1     n1  c1     n1lo s1_amp s2     n2  PR2   long  "
                "ratio    s_ext  n_ext s_end  n_end amp_end PR_end end  cross rms_end  itmax wall_s "
                "Nt_n Nt_PR Nt   Nt_ok Nt_x lam1      lam4")


def table_line(r: dict) -> str:
    return (f"{r['setup']:<11s} {r['J']:<6g} {r['N']:<4d} {r['delta']:<7.0e} {fmt(r['s_c'], '<6.4f')} "
            f"{fmt(r['n_c'], '<3d')} {fmt(r['s1'], '<6.4f')} {fmt(r['n1'], '<3d')} {fmt(r['c1'], '<6.2f')} "
            f"{fmt(r['n1_low'], '<4d')} {fmt(r['s1_amp'], '<6.4f')} {fmt(r['s2'], '<6.4f')} {fmt(r['n2'], '<3d')} {fmt(r['pr2'], '<5.3f')} "
            f"{VERDICT[r['kind2']]:<5s} {fmt(r['ratio2'], '<8.1e')} {fmt(r['s_ext'], '<6.4f')} "
            f"{fmt(r['n_ext'], '<5d')} {r['s_end']:<6.4f} {r['n_end']:<5d} "
            f"{r['amp_end']:<7.3f} {r['pr_end']:<6.3f} {VERDICT[r['kind_end']]:<4s} {r['crossed']:<5s} "
            f"{r['rms_end']:<8.1e} {fmt(r['at_itmax'], '<5d')} {fmt(r['wall'], '<6.0f')} "
            f"{r['newton_mode']:<4d} {r['newton_pr']:<5.3f} {VERDICT[r['newton_kind']]:<4s} "
            f"{'yes' if r['newton_converged'] else 'no':<5s} {r['newton_cross']:<4s} {r['lam1']:<9.2e} "
            f"{r['lam4']:.2e}")


def exponents(rows: list[dict]) -> list[str]:
    """s1 ~ J^a, s2 ~ J^b (and the extended onset s_ext) per setup (the inset's one J has none)."""
    lines = []
    for setup in dict.fromkeys(r["setup"] for r in rows):
        parts = []
        for name in ("s1", "s2", "s_ext"):
            pts = [(r["J"], r[name]) for r in rows if r["setup"] == setup and r[name]]
            beta, err, _ = fits.fit_power(*zip(*pts)) if pts else (math.nan, math.nan, math.nan)
            parts.append(f"{name} ~ J^{beta:.3f} +- {err:.3f} ({len(pts)} J)" if len(pts) >= 2
                         else f"{name}: {len(pts)} J, no fit")
        lines.append(f"{setup}: " + "; ".join(parts))
    return lines


LEGEND = ("paper_cg / quasistatic / finite_rate with [model.extra.excluded_volume]; s1 n1 c1: first "
          "generation (prominence detector for paper_cg, amplitude for the others; c1 its band centroid, n1lo its lowest mode); s1_amp: the amplitude reading (dominant mode above 0.01 a3); s2 n2 PR2 long: the long wave's onset "
          "(first frame after s1 whose largest peak at n <= 0.8 n1_low dominates, amplitude > 0.01 a3), "
          "its PR and verdict (2nd: PR >= 0.4, fold below); ratio: its peak power over the first "
          "generation's at onset; end: the final state's mode, amplitude, PR, verdict; cross: chains "
          "crossed; rms_end: residual RMS force there; itmax: steps at ITMAX (paper_cg); s_ext n_ext: the first "
          "frame from s2 on whose long wave is extended (PR >= 0.4); Nt_*: Newton + the term from the final "
          "state (RMS 1e-8): mode, PR, verdict, converged, chains crossed, lowest and 4th Hessian eigenvalue "
          "(3 rigid motions ~ 0)")


def main(argv=None) -> int:
    parser = common.parser(__doc__.splitlines()[0])
    parser.add_argument("--only", default=None,
                        help="comma-separated setups to run (paper_cg, quasistatic, finite_rate, inset)")
    args = parser.parse_args(argv)
    clock = common.Clock("analysis.fig5_paper_cg_contact", args)
    rows = []
    chosen = setups(args)
    if args.only:
        names = args.only.split(",")
        unknown = sorted(set(names) - {s.name for s in chosen})
        if unknown:
            parser.error(f"--only: got {','.join(unknown)}; accepted: {', '.join(s.name for s in chosen)}")
        chosen = [s for s in chosen if s.name in names]
    for setup in chosen:
        done = common.run(f"fig5_paper_cg_contact_{setup.name}_{common.mode_name(args)}",
                          setup.base, setup.points, args)
        rows += [contact_reading(setup.name, row) for row in done]
    text = "\n".join([LEGEND, "", TABLE_HEADER, *map(table_line, rows), "", *exponents(rows)])
    print(text)
    common.OUTPUT.mkdir(parents=True, exist_ok=True)
    (common.OUTPUT / "fig5_paper_cg_contact.txt").write_text(text + "\n")
    clock.done(None)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

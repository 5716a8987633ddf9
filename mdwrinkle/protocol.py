"""The paper's numerical experiment: the quasi-static shrink of the inner chain.

From the stress-free circular start (plus seeded noise), a2 decreases by
``delta * a2_0`` per step and the rings are relaxed after each step
(section "Second Generation Wrinkling"; the paper uses conjugate gradients,
here OpenMM's L-BFGS ``LocalEnergyMinimizer``, see ``mdwrinkle.relaxation``),
up to ``max_strain`` or the breakdown.

Symmetry breaking.  A circular state that has become unstable sits on a
saddle; a minimizer started on it feels a force ``|lambda| epsilon`` along the
unstable mode, which for the round-off amplitude epsilon stays below any
usable tolerance long after the onset.  With ``symmetry_breaking = "kick"``
(the default) a seeded random displacement of RMS ``noise.kick_amplitude`` is
added every ``noise.kick_interval`` of strain; the stable part of it relaxes
away within the step, the unstable part grows, so the run leaves the circular
branch within one kick interval of the onset.  ``"initial"`` adds noise only at
the start (``noise.amplitude``, the paper's round-off) and shows how much later
the instability then fires.

Run folder (see README "Outputs"): parameters.json, observables.csv,
spectra.npz, trajectory.dcd + topology.pdb, final_state.npz, summary.json,
checkpoint.npz, plots/.  A rerun into the same folder resumes from the last
checkpoint and ends with the same events and final state as an uninterrupted
run; it refuses to resume under different parameters.
"""

from __future__ import annotations

import json
import math
import platform as _platform
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mdwrinkle import __version__
from mdwrinkle.errors import ParameterError, RunFailure
from mdwrinkle.events import OnsetCriteria, chains_cross, first_generation, second_generation
from mdwrinkle.geometry import initial_positions, seeded_noise, split_chains
from mdwrinkle.openmm_system import get_platform
from mdwrinkle.outputs import ObservablesFile, Trajectory, save_npz, write_json
from mdwrinkle.parameters import SystemParameters
from mdwrinkle.relaxation import QuasiStaticRelaxer, StepReport
from mdwrinkle.softmode import unstable_mode
from mdwrinkle.stability import circular_equilibrium, linear_onset
from mdwrinkle.spectra import defect_measure, dominant_mode

#: Event names, in the order they can happen.
EVENTS = ("first_generation", "second_generation", "breakdown")

#: The paper's typical shrink step, delta a2 / a2_0 = 1e-5.
PAPER_DELTA = 1e-5

#: Lowest automatic tolerance (RMS force): OpenMM's L-BFGS, whose line search
#: works on energies, stalls at RMS forces of 1.3e-8 .. 3.4e-8 for N = 200 ..
#: 10^4 with the Fig. 5 constants (analysis/BENCHMARK.md).
TOLERANCE_FLOOR = 5e-8

#: Window (in particles) of the every-step chain-crossing test.
CROSSING_WINDOW = 3


def automatic_tolerance(system: SystemParameters) -> float:
    """RMS-force tolerance of a step (``protocol.tolerance``, or automatic).

    Automatic: ``tolerance_factor`` times ``2 V2 a2_0 * 1e-5``, the force that a
    shrink step of the paper's size (delta = 1e-5) applies to an inner
    particle.  It does not grow with delta: a looser tolerance would also let
    an unstable circular state sit longer on its saddle (the force along the
    unstable mode must exceed the tolerance before the minimizer follows it).
    It is never below :data:`TOLERANCE_FLOOR`: a2_0 falls as 1/N, and the
    bare value drops below what OpenMM's L-BFGS reaches from N ~ 2000 on.
    """
    p, m = system.protocol, system.model
    if p.tolerance > 0:
        return p.tolerance
    return max(TOLERANCE_FLOOR, p.tolerance_factor * 2.0 * m.V2 * PAPER_DELTA * m.a2_0)


def number_of_steps(system: SystemParameters) -> int:
    """Shrink steps from zero strain to ``max_strain``."""
    return int(math.floor(system.protocol.max_strain / system.protocol.delta + 1e-9))


def kick_every(system: SystemParameters) -> int:
    """Steps between two kicks: ``kick_interval / delta``, at least one."""
    return max(1, int(round(system.noise.kick_interval / system.protocol.delta)))


def versions() -> dict[str, str]:
    import mdtraj
    import openmm
    import scipy

    return {"mdwrinkle": __version__, "openmm": openmm.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "mdtraj": mdtraj.__version__,
            "python": _platform.python_version()}


def conventions(system: SystemParameters) -> dict[str, str]:
    """Which reading of the two ambiguities of the paper a result uses."""
    return {
        "V_pairing": "equation: V1 on the outer chain 1, V2 on the inner chain 2 (swap V1 and V2 "
                     "in the system file for the text's reading)",
        "bending": system.model.bending,
        "symmetry_breaking": system.protocol.symmetry_breaking,
    }


def linear_prediction(system: SystemParameters) -> dict[str, Any]:
    """The linear-stability onset of the circular state (``mdwrinkle.stability``)."""
    onset = linear_onset(system.model, max_strain=system.protocol.max_strain)
    return {"onset_strain": onset.onset_strain, "mode": onset.mode}


@dataclass
class RunState:
    """What the loop carries from step to step (and what a checkpoint holds)."""

    step: int = 0
    events: dict[str, dict] = field(default_factory=dict)
    event_positions: dict[str, np.ndarray] = field(default_factory=dict)
    spectra_strain: list[float] = field(default_factory=list)
    spectra_outer: list[np.ndarray] = field(default_factory=list)
    spectra_inner: list[np.ndarray] = field(default_factory=list)
    finished: bool = False
    status: str = "running"
    message: str = ""


class ShrinkRun:
    """A quasi-static shrink run writing into ``folder``.

    Parameters
    ----------
    system : SystemParameters
    folder : path
        Run folder; created if missing.  If it holds a checkpoint of the same
        parameters the run continues from it.
    overwrite : bool
        Start afresh even if the folder holds a run.
    progress : bool
        Show a progress bar (tqdm) on the terminal.
    """

    def __init__(self, system: SystemParameters, folder: str | Path, overwrite: bool = False,
                 progress: bool = False):
        get_platform(system.protocol.platform)  # fail before any work
        self.system = system
        self.folder = Path(folder)
        self.progress = progress
        self.tolerance = automatic_tolerance(system)
        self.n_steps = number_of_steps(system)
        self.kick_every = kick_every(system)
        self.criteria = OnsetCriteria(threshold=system.protocol.onset_fraction * system.model.a3)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.checkpoint_path = self.folder / "checkpoint.npz"
        self.parameters_path = self.folder / "parameters.json"
        checkpoint = None if overwrite else self._load_checkpoint()
        self.state = RunState()
        model = system.model
        start = initial_positions(model) + seeded_noise(2 * model.N, system.noise.amplitude,
                                                        system.noise.seed, draw=0)
        self.relaxer = QuasiStaticRelaxer(
            model, start, a2=model.a2_0, tolerance=self.tolerance,
            max_residual=system.protocol.max_residual_factor * self.tolerance,
            platform=system.protocol.platform, max_iterations=system.protocol.max_iterations,
        )
        if checkpoint is None:
            write_json(self.parameters_path, {"parameters": system.to_dict(), "versions": versions()})
            self.observables = ObservablesFile(self.folder / "observables.csv", keep_rows=None)
            self.trajectory = Trajectory(self.folder, start, keep_frames=None)
        else:
            self._restore(checkpoint)
        self.prediction = linear_prediction(system)

    # ------------------------------------------------------------ checkpoints
    def _load_checkpoint(self):
        if not self.checkpoint_path.exists():
            return None
        saved = json.loads(self.parameters_path.read_text())["parameters"]
        wanted = self.system.to_dict()
        if saved != wanted:
            diffs = [f"{s}.{k}: {saved[s].get(k)!r} in the folder, {v!r} now"
                     for s in wanted for k, v in wanted[s].items() if saved.get(s, {}).get(k) != v]
            raise ParameterError(
                f"{self.folder}: holds a run with other parameters ({'; '.join(diffs)}); "
                "refusing to resume. Use another --out folder or --overwrite."
            )
        with np.load(self.checkpoint_path, allow_pickle=False) as data:
            return {k: data[k] for k in data.files}

    def _restore(self, checkpoint) -> None:
        meta = json.loads(str(checkpoint["meta"]))
        s = self.state
        s.step, s.events, s.finished = meta["step"], meta["events"], meta["finished"]
        s.status, s.message = meta["status"], meta["message"]
        s.event_positions = {name: checkpoint[f"event_{name}"] for name in s.events}
        s.spectra_strain = list(checkpoint["spectra_strain"])
        s.spectra_outer = list(checkpoint["spectra_outer"])
        s.spectra_inner = list(checkpoint["spectra_inner"])
        self.relaxer.restore({"current": checkpoint["current"], "previous": checkpoint["previous"],
                              "a2": float(checkpoint["a2"])})
        self.observables = ObservablesFile(self.folder / "observables.csv", keep_rows=meta["rows"])
        self.trajectory = Trajectory(self.folder, checkpoint["current"], keep_frames=meta["frames"])

    def _checkpoint(self) -> None:
        s = self.state
        self.trajectory.save()
        self._save_spectra()
        meta = {"step": s.step, "events": s.events, "finished": s.finished, "status": s.status,
                "message": s.message, "rows": self.observables.rows,
                "frames": len(self.trajectory.frames)}
        relaxer = self.relaxer.state()
        save_npz(self.checkpoint_path, meta=np.array(json.dumps(meta)),
                 current=relaxer["current"], previous=relaxer["previous"], a2=relaxer["a2"],
                 spectra_strain=np.array(s.spectra_strain), spectra_outer=self._spectra(s.spectra_outer),
                 spectra_inner=self._spectra(s.spectra_inner),
                 **{f"event_{k}": v for k, v in s.event_positions.items()})

    def _spectra(self, rows) -> np.ndarray:
        return np.array(rows) if rows else np.zeros((0, self.system.model.N // 2 + 1))

    def _save_spectra(self) -> None:
        s = self.state
        n = np.arange(self.system.model.N // 2 + 1)
        save_npz(self.folder / "spectra.npz", mode=n, strain=np.array(s.spectra_strain),
                 outer=self._spectra(s.spectra_outer), inner=self._spectra(s.spectra_inner))

    # ------------------------------------------------------------ recording
    def strain_of(self, step: int) -> float:
        return step * self.system.protocol.delta

    def _observe(self, positions: np.ndarray, report: StepReport | None) -> None:
        """Append a row to observables.csv and the spectra of both chains."""
        outer, inner = split_chains(positions)
        outer_peak, outer_power = dominant_mode(outer)
        inner_peak, inner_power = dominant_mode(inner)
        energies = self.relaxer.rings.energy_terms()
        strain = self.strain_of(self.state.step)
        self.observables.append({
            "step": self.state.step, "strain": f"{strain:.10g}", "a2": repr(self.relaxer.a2),
            "energy": repr(sum(energies.values())), **{k: repr(v) for k, v in energies.items()},
            "rms_force": repr(report.rms_force) if report else "nan",
            "max_force": repr(report.max_force) if report else "nan",
            "minimizer_calls": report.minimizer_calls if report else 0,
            "outer_mode": outer_peak.mode, "outer_amplitude": repr(outer_peak.amplitude),
            "outer_wavelength": repr(outer_peak.wavelength), "inner_mode": inner_peak.mode,
            "inner_amplitude": repr(inner_peak.amplitude),
            "outer_radius": repr(outer_peak.radius), "inner_radius": repr(inner_peak.radius),
            "defect": repr(defect_measure(outer)),
        })
        self.state.spectra_strain.append(strain)
        self.state.spectra_outer.append(outer_power)
        self.state.spectra_inner.append(inner_power)

    def _record_event(self, name: str, positions: np.ndarray, peak=None) -> None:
        strain = self.strain_of(self.state.step)
        record: dict[str, Any] = {"strain": strain, "step": self.state.step, "a2": self.relaxer.a2}
        if peak is not None:
            record.update(mode=int(peak.mode), amplitude=peak.amplitude, wavelength=peak.wavelength,
                          defect=defect_measure(split_chains(positions)[0]))
        self.state.events[name] = record
        self.state.event_positions[name] = positions.copy()

    def _detect(self, positions: np.ndarray) -> list[str]:
        """Check the relaxed state for events; returns the names of those that fired.

        Several can fire in one step (a coarse step, or a subcritical onset,
        may go from the circle straight to crossed chains; the first
        generation is then recorded too).  A second generation is not looked
        for in a state whose chains cross: that is no wrinkle pattern.
        """
        events = self.state.events
        fired = []
        outer = split_chains(positions)[0]
        crossed = "breakdown" not in events and chains_cross(positions, window=CROSSING_WINDOW)
        if "first_generation" not in events:
            peak, _ = dominant_mode(outer)
            if first_generation(peak, self.criteria):
                self._record_event("first_generation", positions, peak)
                fired.append("first_generation")
        elif "second_generation" not in events and not crossed:  # crossed chains are no pattern
            peak = second_generation(outer, events["first_generation"]["mode"], self.criteria)
            if peak is not None:
                self._record_event("second_generation", positions, peak)
                fired.append("second_generation")
        if crossed:
            self._record_event("breakdown", positions)
            fired.append("breakdown")
        return fired

    def _diverged_through_crossing(self, before: np.ndarray, message: str) -> bool:
        """Handle a relaxation that failed: breakdown if the chains crossed on the way.

        When the circle goes unstable with little bending stiffness (e.g. the
        zigzag of the "neighbor" definition at small J), L-BFGS can run
        through the crossing into a singular state (two particles of a chain
        on top of each other) where it cannot converge.  If the state it
        stopped in has crossed chains, that is the breakdown: it is recorded
        (with the failed state as its positions, and the first generation at
        the same step if it had not fired yet, its mode from the Hessian at
        the step's start) and the run ends normally.  Returns False (the
        failure stands) if the chains do not cross.
        """
        failed = self.relaxer.rings.positions()
        if not chains_cross(failed):
            return False
        s = self.state
        note = f"the relaxation of this step diverged through the chains crossing ({message})"
        if "first_generation" not in s.events:
            self._record_event("first_generation", failed, dominant_mode(split_chains(failed)[0])[0])
            self._resolve_growing_mode(before)
            s.events["first_generation"].update(mode=s.events["first_generation"]["growing_mode"],
                                                relaxation="diverged")
        self._record_event("breakdown", failed)
        s.events["breakdown"]["relaxation"] = "diverged"
        self.relaxer.rings.set_positions(self.relaxer.current)
        s.finished, s.status, s.message = True, "breakdown", note
        return True

    def _on_circular_branch(self, previous: np.ndarray) -> np.ndarray:
        """The previous relaxed state with each chain scaled about its centroid to the
        radius of the circular equilibrium at this step's strain (closed form,
        ``stability.circular_equilibrium``): a state of this step's a2 near
        equilibrium on the circular branch, that keeps the previous state's
        shape.  (The Hessian of a state far from equilibrium says nothing of
        its stability, and the extrapolated guess is no better when every
        step is kicked.)"""
        radii = circular_equilibrium(self.system.model, self.strain_of(self.state.step))
        scaled = previous.copy()
        n = self.system.model.N
        for chain, radius in zip((slice(0, n), slice(n, 2 * n)), radii):
            rel = previous[chain] - previous[chain].mean(axis=0)
            scaled[chain] = previous[chain].mean(axis=0) + rel * radius / np.linalg.norm(rel, axis=1).mean()
        return scaled

    def _resolve_growing_mode(self, before: np.ndarray) -> None:
        """Name the mode that goes unstable in the step where the circle was left.

        A subcritical instability jumps within one step from the circle to a
        large-amplitude state whose dominant mode need not be the one that
        went unstable.  So the lowest Hessian eigenvectors are computed (from
        OpenMM forces: ``mdwrinkle.softmode``) at the circular state of this
        step's a2 (see :meth:`_on_circular_branch`), before the minimizer
        moved anything, and the dominant shape mode of the softest one is
        recorded as ``growing_mode`` of the first-generation event, with its
        eigenvalue (negative: the mode that went unstable).
        ``mode`` stays the dominant mode of the relaxed state.  The context
        is left as it was.
        """
        event = self.state.events["first_generation"]
        rings = self.relaxer.rings
        soft = unstable_mode(rings, self._on_circular_branch(before))
        rings.set_positions(self.relaxer.current)
        event["growing_mode"] = event["mode"] if soft is None else soft.mode
        event["growing_eigenvalue"] = None if soft is None else soft.eigenvalue

    # ------------------------------------------------------------ the loop
    def run(self, max_steps: int | None = None,
            on_step: Callable[[int], None] | None = None) -> dict[str, Any]:
        """Shrink until ``max_strain`` (or breakdown); returns the summary.

        ``max_steps`` stops this call after that many steps with a checkpoint
        (as an interruption would), for tests and for splitting long runs.
        """
        p = self.system.protocol
        s = self.state
        started = time.perf_counter()
        if s.step == 0 and not s.finished and self.observables.rows == 0:
            self.relaxer.relax(self.system.model.a2_0)  # relax the initial noise at zero strain
            self.relaxer.forget_history()
            self._observe(self.relaxer.current, None)
            self.trajectory.append(self.relaxer.current)
        bar = self._progress_bar()
        last = self.n_steps if max_steps is None else min(self.n_steps, s.step + max_steps)
        try:
            while not s.finished and s.step < last:
                s.step += 1
                kick = None
                if p.symmetry_breaking == "kick" and s.step % self.kick_every == 0:
                    kick = seeded_noise(2 * self.system.model.N, self.system.noise.kick_amplitude,
                                        self.system.noise.seed, draw=s.step)
                # the last relaxed state; the relaxer replaces ``current``, never
                # modifies it in place, so holding the reference needs no copy
                before = self.relaxer.current
                a2 = self.system.model.a2_at(self.strain_of(s.step))
                try:
                    report = self.relaxer.relax(a2, kick)
                except RunFailure as exc:
                    if not self._diverged_through_crossing(before, str(exc)):
                        raise
                    self._checkpoint()
                    break
                positions = self.relaxer.current
                fired = self._detect(positions)
                if "first_generation" in fired:
                    self._resolve_growing_mode(before)
                if fired or s.step % p.report_every == 0:
                    self._observe(positions, report)
                if fired or s.step % p.trajectory_every == 0:
                    self.trajectory.append(positions)
                if "breakdown" in fired and p.stop_at_breakdown:
                    s.finished, s.status = True, "breakdown"
                if s.step >= self.n_steps:
                    s.finished, s.status = True, s.status if s.status != "running" else "completed"
                if s.finished or s.step % p.checkpoint_every == 0:
                    self._checkpoint()
                if bar is not None:
                    bar.update(1)
                    for event in fired:
                        bar.write(f"  {event} at strain {self.strain_of(s.step):.5f}")
                if on_step is not None:
                    on_step(s.step)
        except RunFailure as exc:
            s.finished, s.status, s.message = True, "failed", str(exc)
            self._checkpoint()
            self._finish(time.perf_counter() - started)
            raise
        finally:
            if bar is not None:
                bar.close()
        if not s.finished:
            self._checkpoint()
        return self._finish(time.perf_counter() - started)

    def _progress_bar(self):
        if not self.progress:
            return None
        from tqdm import tqdm

        return tqdm(total=self.n_steps, initial=self.state.step, unit="step", desc="shrink",
                    dynamic_ncols=True)

    def _finish(self, seconds: float) -> dict[str, Any]:
        """Write final_state.npz and summary.json (also for an unfinished or failed run)."""
        s = self.state
        events = s.events
        final = self.relaxer.current
        save_npz(self.folder / "final_state.npz", positions=final, a2=self.relaxer.a2,
                 strain=self.strain_of(s.step), step=s.step,
                 **{f"{k}_positions": v for k, v in s.event_positions.items()},
                 **{f"{k}_a2": events[k]["a2"] for k in events})
        self.trajectory.save()
        self._save_spectra()

        def brief(name, with_mode=True):
            if name not in events:
                return None
            e = events[name]
            if not with_mode:
                return {"strain": e["strain"]}
            return {"strain": e["strain"], "mode": e["mode"], "growing_mode": e.get("growing_mode", e["mode"])}

        summary = {
            "first_generation": brief("first_generation"),
            "second_generation": brief("second_generation"),
            "breakdown": brief("breakdown", with_mode=False),
            "status": s.status, "message": s.message, "finished": s.finished,
            "steps": s.step, "final_strain": self.strain_of(s.step),
            "events": events, "linear_stability": self.prediction,
            "tolerance": self.tolerance, "kick_every_steps": self.kick_every,
            "conventions": conventions(self.system),
            "parameters": self.system.to_dict(), "versions": versions(),
            "wall_seconds_this_call": seconds,
        }
        write_json(self.folder / "summary.json", summary)
        return summary


def run_shrink(system: SystemParameters, folder: str | Path, **options) -> dict[str, Any]:
    """Run (or resume) a shrink into ``folder``; returns the summary dict."""
    run_options = {k: options.pop(k) for k in ("max_steps", "on_step") if k in options}
    return ShrinkRun(system, folder, **options).run(**run_options)

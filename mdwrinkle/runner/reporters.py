"""Reporters of a run: each owns one output and says when it next wants a report.

In the style of OpenMM's ``app`` reporters (``describeNextReport`` /
``report``): the run (:class:`mdwrinkle.runner.shrink_run.ShrinkRun`) asks each reporter
for the next step it wants (:meth:`Reporter.next_report`) and calls
:meth:`Reporter.report` then, and also at every step where an event fired
when the reporter's :attr:`Reporter.on_events` is set (so each event's state
is in the observables, the spectra and the trajectory).  At a checkpoint the
run collects each reporter's :meth:`Reporter.checkpoint` and later hands it
back to :meth:`Reporter.resume`, which checks the reporter's file against it,
repairs what it can and says what it did.

A new observable is a column of :data:`mdwrinkle.runner.files.OBSERVABLE_COLUMNS`
filled in :meth:`ObservablesReporter._row`; a new output is a new reporter
added in :meth:`mdwrinkle.runner.shrink_run.ShrinkRun.make_reporters`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.files import ObservablesFile, Trajectory, save_npy, save_npz
from mdwrinkle.model.reference import TERMS
from mdwrinkle.detect.spectra import StateSpectra, defect_measures, transform_together

if TYPE_CHECKING:  # pragma: no cover
    from mdwrinkle.runner.shrink_run import ShrinkRun
    from mdwrinkle.protocols.stepper import StepReport


class Reporter:
    """Base class: a report every ``every`` steps (and at events if ``on_events``)."""

    #: Key of this reporter's part of a checkpoint.
    name = "reporter"
    #: Also report at a step where an event fired.
    on_events = True
    #: Also report at the step where the run finishes.
    on_finish = False

    def __init__(self, every: int):
        self.every = int(every)

    def next_report(self, step: int) -> int:
        """The next step after ``step`` at which this reporter wants a report."""
        return (step // self.every + 1) * self.every

    def report(self, run: "ShrinkRun", step_report: "StepReport | None") -> None:
        """Record the run's current state (``step_report`` is None for the start)."""

    def checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """``(meta, arrays)`` this reporter needs to resume; flush its file first."""
        self.save()
        return {}, {}

    def resume(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> list[str]:
        """Continue from a checkpoint; returns notes on what was repaired."""
        return []

    def save(self) -> None:
        """Bring the file up to date (at checkpoints and at the end)."""

    def close(self) -> None:
        """Release the file."""


@dataclass(frozen=True)
class PendingRow:
    """A reported state whose observables row is not computed yet (:class:`ObservablesReporter`)."""

    step: int
    strain: float
    a2: float
    time: float
    step_report: "StepReport | None"
    spectra: StateSpectra  # holds the state's positions (never changed in place)


class ObservablesReporter(Reporter):
    """``observables.csv``: a row of energies, residuals and modes (see its header).

    Rows are computed and written in blocks, off the stepping's path: a
    report keeps the state (:class:`PendingRow`); every :attr:`block_rows`
    reports, at every checkpoint and at the run's end (:meth:`save`), the
    block's rows are computed, their energies by term from the run's engine
    one state after another, the Fourier transforms and defect measures of
    all its states in one pass, and written.  A row thus reaches the file at most
    ``block_rows`` reports after its state, and a checkpoint's count of rows
    is always on disk.  Computing a block together, with the engine's and
    the Fourier code's data at hand, costs a third less than a row at each
    report between the steps (analysis/report_cost.py).
    """

    name = "observables"
    #: Reports whose rows are computed and written together.
    block_rows = 16

    def __init__(self, folder: Path, every: int):
        super().__init__(every)
        self.path = Path(folder) / "observables.csv"
        self.file: ObservablesFile | None = None
        self.pending: deque[PendingRow] = deque()
        self.engine = None

    def start(self) -> None:
        self.file = ObservablesFile(self.path, keep_rows=None)

    @property
    def rows(self) -> int:
        """Rows reported so far: written, and pending."""
        return self.file.rows + len(self.pending)

    def report(self, run, step_report) -> None:
        stepper = run.stepper
        self.engine = stepper.engine
        self.pending.append(PendingRow(step=run.step, strain=stepper.strain, a2=stepper.a2,
                                       time=getattr(stepper, "time", float("nan")),
                                       step_report=step_report, spectra=run.state_spectra()))
        if len(self.pending) >= self.block_rows:
            self.save()

    def save(self) -> None:
        """Compute and write the pending rows (the engine is left at the rest length it had)."""
        if not self.pending:
            return
        engine = self.engine
        a2 = engine.a2
        outer = [state.spectra.analysis("outer") for state in self.pending]
        transform_together(outer + [state.spectra.analysis("inner") for state in self.pending])
        defects = defect_measures(outer)
        try:
            for defect in defects:
                self.file.append(self._row(self.pending[0], engine, defect))
                self.pending.popleft()
        finally:
            engine.set_a2(a2)

    @staticmethod
    def _row(state: PendingRow, engine, defect: float) -> dict[str, Any]:
        """The observables row of one reported state (``defect``: its outer chain's
        :func:`~mdwrinkle.detect.spectra.defect_measure`)."""
        spectra, step_report = state.spectra, state.step_report
        outer_peak, _ = spectra.of("outer")
        inner_peak, _ = spectra.of("inner")
        energies = engine.energy_terms(spectra.positions, state.a2)
        return {
            "step": state.step, "strain": f"{state.strain:.10g}", "a2": repr(state.a2),
            "time": repr(state.time),
            "energy": repr(sum(energies.values())), **{k: repr(energies[k]) for k in TERMS},
            "extra_terms": repr(sum(v for k, v in energies.items() if k not in TERMS)),
            "rms_force": repr(step_report.rms_force) if step_report else "nan",
            "max_force": repr(step_report.max_force) if step_report else "nan",
            "work": step_report.work if step_report else 0,
            "outer_mode": outer_peak.mode, "outer_amplitude": repr(outer_peak.amplitude),
            "outer_wavelength": repr(outer_peak.wavelength), "inner_mode": inner_peak.mode,
            "inner_amplitude": repr(inner_peak.amplitude),
            "outer_radius": repr(outer_peak.radius), "inner_radius": repr(inner_peak.radius),
            "defect": repr(float(defect)),
        }

    def checkpoint(self):
        self.save()
        return {"rows": self.file.rows, "last_step": self.file.last_step}, {}

    def resume(self, meta, arrays) -> list[str]:
        self.pending.clear()
        self.file, notes = ObservablesFile.resume(self.path, meta["rows"], meta.get("last_step"))
        return notes

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


class SpectraReporter(Reporter):
    """``spectra.npz``: power spectra of both chains' radial displacement per recorded state.

    Like :class:`ObservablesReporter`'s rows, the spectra are computed in
    blocks of :attr:`block_rows` reports (and at every save) from the states kept.
    """

    name = "spectra"
    block_rows = ObservablesReporter.block_rows

    def __init__(self, folder: Path, every: int, n_particles: int):
        super().__init__(every)
        self.path = Path(folder) / "spectra.npz"
        self.n_modes = n_particles // 2 + 1
        self.strain: list[float] = []
        self.step: list[int] = []
        self.outer: list[np.ndarray] = []
        self.inner: list[np.ndarray] = []
        self.pending: list[StateSpectra] = []  # states reported, spectra not yet computed
        self.saved_rows: int | None = None  # rows in the file (None: not written yet)

    def report(self, run, step_report) -> None:
        self.strain.append(run.stepper.strain)
        self.step.append(run.step)
        self.pending.append(run.state_spectra())
        if len(self.pending) >= self.block_rows:
            self._compute()

    def _compute(self) -> None:
        for spectra in self.pending:
            self.outer.append(spectra.of("outer")[1])
            self.inner.append(spectra.of("inner")[1])
        self.pending.clear()

    def _array(self, rows) -> np.ndarray:
        return np.array(rows) if rows else np.zeros((0, self.n_modes))

    def arrays(self) -> dict[str, np.ndarray]:
        self._compute()
        return {"mode": np.arange(self.n_modes), "strain": np.array(self.strain, dtype=float),
                "step": np.array(self.step, dtype=np.int64),
                "outer": self._array(self.outer), "inner": self._array(self.inner)}

    def save(self) -> None:
        """Write the file, unless it holds every row already (the final checkpoint wrote it)."""
        if self.saved_rows != len(self.step):
            save_npz(self.path, **self.arrays())
            self.saved_rows = len(self.step)

    def checkpoint(self):
        self.save()
        return {}, {f"spectra_{k}": v for k, v in self.arrays().items()}

    def resume(self, meta, arrays) -> list[str]:
        self.strain = list(arrays["spectra_strain"])
        self.step = [int(s) for s in arrays["spectra_step"]]
        self.outer = list(arrays["spectra_outer"])
        self.inner = list(arrays["spectra_inner"])
        self.pending.clear()
        self.saved_rows = None
        self.save()
        return []


class TrajectoryReporter(Reporter):
    """``trajectory.dcd`` + ``topology.pdb`` (mdtraj), and ``trajectory_strain.npy``
    (the strain of each frame)."""

    name = "trajectory"

    def __init__(self, folder: Path, every: int):
        super().__init__(every)
        self.folder = Path(folder)
        self.trajectory: Trajectory | None = None
        self.strain: list[float] = []
        self.saved_frames: int | None = None  # frames in the files (None: not written yet)

    def start(self, positions: np.ndarray) -> None:
        self.trajectory = Trajectory(self.folder, positions, keep_frames=None)

    def report(self, run, step_report) -> None:
        self.trajectory.append(run.stepper.positions)
        self.strain.append(run.stepper.strain)

    def save(self) -> None:
        """Write the files, unless they hold every frame already (the final checkpoint wrote them)."""
        if self.saved_frames != len(self.strain):
            self.trajectory.save()
            save_npy(self.folder / "trajectory_strain.npy", np.array(self.strain))
            self.saved_frames = len(self.strain)

    def checkpoint(self):
        self.save()
        return {"frames": len(self.trajectory.frames)}, {"trajectory_strain": np.array(self.strain)}

    def resume(self, meta, arrays) -> list[str]:
        self.trajectory, notes = Trajectory.resume(self.folder, meta["frames"])
        self.strain = list(arrays["trajectory_strain"])
        return notes


class CheckpointReporter(Reporter):
    """``checkpoint.npz`` every ``every`` steps (the run writes it; see ``ShrinkRun.write_checkpoint``)."""

    name = "checkpoint"
    on_events = False
    on_finish = True  # the finished state is what a rerun finds

    def report(self, run, step_report) -> None:
        run.write_checkpoint()


class ProgressReporter(Reporter):
    """A progress bar (tqdm) on the terminal, with a line per event."""

    name = "progress"

    def __init__(self, total: int, initial: int):
        super().__init__(1)
        from tqdm import tqdm

        self.bar = tqdm(total=total, initial=initial, unit="step", desc="shrink", dynamic_ncols=True)
        self.seen: set[str] = set()

    def report(self, run, step_report) -> None:
        self.bar.update(run.step - self.bar.n)
        for name, event in run.detector.events.items():
            if name not in self.seen:
                self.seen.add(name)
                mode = f", mode n = {event['mode']}" if "mode" in event else ""
                self.bar.write(f"  {name} at strain {event['strain']:.5f}{mode}")

    def close(self) -> None:
        self.bar.close()


def checked(condition: bool, message: str) -> None:
    """Raise a one-line ParameterError (a resume that cannot continue) unless ``condition``."""
    if not condition:
        raise ParameterError(message)

"""Reporters of a run: each owns one output and says when it next wants a report.

In the style of OpenMM's ``app`` reporters (``describeNextReport`` /
``report``), a reporter sees the run only as a
:class:`~mdwrinkle.runner.view.RunView` (its step, state, parameters, folder
and events), never the run itself; this module imports nothing of the run
loop.  The loop (:mod:`mdwrinkle.runner.shrink_run`) calls, in this order:

* :meth:`Reporter.start` once, when a run starts afresh (not on a resume);
* :meth:`Reporter.next_report` for the next step a reporter wants, and
  :meth:`Reporter.report` then, also at every step where an event fired when
  the reporter's :attr:`Reporter.on_events` is set (so each event's state is
  in the observables, the spectra and the trajectory) and at the step where
  the run finishes when :attr:`Reporter.on_finish` is set;
* :meth:`Reporter.checkpoint` at each checkpoint, which the loop writes (every
  ``protocol.checkpoint_every`` steps, at a signal, at a failure and at the
  end): the reporter flushes its file and returns its part; a rerun hands that
  part back to :meth:`Reporter.resume`, which checks the reporter's file
  against it, repairs what it can and says what it did;
* :meth:`Reporter.save` at the end, and :meth:`Reporter.close` for the
  reporters the loop made for one call (the progress bar).

A new observable is a column of :data:`mdwrinkle.runner.files.OBSERVABLE_COLUMNS`
filled in :meth:`ObservablesReporter._row`; a new output is a new reporter
added in :meth:`mdwrinkle.runner.shrink_run.ShrinkRun.make_reporters`, its file's
name in :mod:`mdwrinkle.runner.folder`.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.files import ObservablesFile, Trajectory, save_npy, save_npz
from mdwrinkle.runner.folder import (CHECKPOINT_FILE, OBSERVABLES_FILE, SPECTRA_FILE, TOPOLOGY_FILE,
                                     TRAJECTORY_FILE, TRAJECTORY_STRAIN_FILE)
from mdwrinkle.runner.untrusted import rows_checksum
from mdwrinkle.runner.view import RunView
from mdwrinkle.model.reference import TERMS
from mdwrinkle.detect.spectra import StateSpectra, defect_measures, transform_together

if TYPE_CHECKING:  # pragma: no cover
    from mdwrinkle.protocols.stepper import StepReport


def next_multiple(step: int, every: int) -> int:
    """The first multiple of ``every`` after ``step``: the schedule of a report (or a
    checkpoint) every ``every`` steps."""
    return (step // every + 1) * every


class Reporter:
    """Base class: a report every ``every`` steps (and at events if ``on_events``).

    Every method the run loop calls on a reporter is here, with a default: a
    subclass overrides those it needs (see the module's docstring for when
    each is called).  A reporter sees the run as a
    :class:`~mdwrinkle.runner.view.RunView` and never calls back into it.
    """

    #: Key of this reporter's part of a checkpoint.
    name = "reporter"
    #: Also report at a step where an event fired.
    on_events = True
    #: Also report at the step where the run finishes.
    on_finish = False

    def __init__(self, every: int):
        self.every = int(every)

    def start(self, run: RunView) -> None:
        """A run starts afresh at ``run``'s state (before its first report): create the
        output (a header, a topology).  Not called on a resume (:meth:`resume` is).
        Default: nothing."""

    def next_report(self, step: int) -> int:
        """The next step after ``step`` at which this reporter wants a report."""
        return next_multiple(step, self.every)

    def report(self, run: RunView, step_report: "StepReport | None") -> None:
        """Record the run's current state (``step_report`` is None for the start).
        Default: nothing."""

    def checkpoint(self) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
        """``(meta, arrays)`` this reporter needs to resume, for the checkpoint the run
        loop writes now; flush its file first.  Default: save, and nothing to keep.
        The meta is JSON; the arrays' names must not clash with other reporters'."""
        self.save()
        return {}, {}

    def resume(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> list[str]:
        """Continue from this reporter's part of a checkpoint (``meta``, and all the
        checkpoint's ``arrays``); returns notes on what was repaired.  Default: nothing."""
        return []

    def save(self) -> None:
        """Bring the file up to date (at checkpoints and at the end).  Default: nothing."""

    def close(self) -> None:
        """Release the file (or the terminal).  Default: nothing."""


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
    """:data:`~mdwrinkle.runner.folder.OBSERVABLES_FILE`: a row of energies, residuals and
    modes per report (see its header).

    Rows are computed and written in blocks, off the stepping's path: a
    report keeps the state (:class:`PendingRow`); every :attr:`block_rows`
    reports, at every checkpoint and at the run's end (:meth:`save`), the
    block's rows are computed, their energies by term from the run's engine
    one state after another, the Fourier transforms and defect measures of
    all its states in one pass, and written.  A row thus reaches the file at most
    ``block_rows`` reports after its state, and a checkpoint's count of rows
    is always on disk.  Computing a block together, with the engine's and
    the Fourier code's data at hand, is cheaper than a row at each report
    between the steps (analysis/BENCHMARK.md, "Detection and reporting
    beside the stepping").
    """

    name = "observables"
    #: Reports whose rows are computed and written together.
    block_rows = 16

    def __init__(self, folder: Path, every: int):
        super().__init__(every)
        self.path = Path(folder) / OBSERVABLES_FILE
        self.file: ObservablesFile | None = None
        self.pending: deque[PendingRow] = deque()
        self.engine = None

    def start(self, run: RunView) -> None:
        """Write the header (the column names and their meanings)."""
        self.file = ObservablesFile(self.path, keep_rows=None)

    @property
    def rows(self) -> int:
        """Rows reported so far: written, and pending."""
        return self.file.rows + len(self.pending)

    def report(self, run, step_report) -> None:
        self.engine = run.engine
        self.pending.append(PendingRow(step=run.step, strain=run.strain, a2=run.a2,
                                       time=run.time, step_report=step_report,
                                       spectra=run.state_spectra()))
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
        """The rows on disk, the last one's step, and the SHA-256 of those rows (a resume
        refuses a kept row that was changed)."""
        self.save()
        rows = self.file.rows
        return {"rows": rows, "last_step": self.file.last_step,
                "rows_sha256": rows_checksum(self.path, rows)}, {}

    def resume(self, meta, arrays) -> list[str]:
        self.pending.clear()
        rows = meta["rows"]
        saved = meta.get("rows_sha256")
        if saved is not None and rows_checksum(self.path, rows) not in (None, saved):
            raise ParameterError(
                f"{self.path}: a row kept by the checkpoint (rows 1 to {rows}) differs from the "
                "checkpoint's checksum (changed or corrupted); cannot resume; start afresh "
                "(overwrite=True)")
        self.file, notes = ObservablesFile.resume(self.path, rows, meta.get("last_step"))
        return notes

    def close(self) -> None:
        if self.file is not None:
            self.file.close()


class SpectraReporter(Reporter):
    """:data:`~mdwrinkle.runner.folder.SPECTRA_FILE`: power spectra of both chains' radial
    displacement per recorded state.

    Like :class:`ObservablesReporter`'s rows, the spectra are computed in
    blocks of :attr:`block_rows` reports (and at every save) from the states kept.
    """

    name = "spectra"
    block_rows = ObservablesReporter.block_rows

    def __init__(self, folder: Path, every: int, n_particles: int):
        super().__init__(every)
        self.path = Path(folder) / SPECTRA_FILE
        self.n_modes = n_particles // 2 + 1
        self.strain: list[float] = []
        self.step: list[int] = []
        self.outer: list[np.ndarray] = []
        self.inner: list[np.ndarray] = []
        self.pending: list[StateSpectra] = []  # states reported, spectra not yet computed
        self.saved_rows: int | None = None  # rows in the file (None: not written yet)

    def report(self, run, step_report) -> None:
        self.strain.append(run.strain)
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
        rows = np.shape(arrays["spectra_step"])
        if not (len(rows) == 1 and np.shape(arrays["spectra_strain"]) == rows
                and all(np.shape(arrays[f"spectra_{chain}"]) in ((rows[0], self.n_modes), (0, 0))
                        for chain in ("outer", "inner"))):
            raise ParameterError(f"{self.path.parent / CHECKPOINT_FILE}: its spectra are not "
                                 f"(rows, {self.n_modes}) arrays of one row per step; cannot "
                                 "resume; start afresh (overwrite=True)")
        self.strain = list(arrays["spectra_strain"])
        self.step = [int(s) for s in arrays["spectra_step"]]
        self.outer = list(arrays["spectra_outer"])
        self.inner = list(arrays["spectra_inner"])
        self.pending.clear()
        self.saved_rows = None
        self.save()
        return []


class TrajectoryReporter(Reporter):
    """:data:`~mdwrinkle.runner.folder.TRAJECTORY_FILE` on
    :data:`~mdwrinkle.runner.folder.TOPOLOGY_FILE` (mdtraj), and
    :data:`~mdwrinkle.runner.folder.TRAJECTORY_STRAIN_FILE` (the strain of each frame)."""

    name = "trajectory"

    def __init__(self, folder: Path, every: int):
        super().__init__(every)
        self.folder = Path(folder)
        self.paths = (self.folder / TRAJECTORY_FILE, self.folder / TOPOLOGY_FILE)
        self.trajectory: Trajectory | None = None
        self.strain: list[float] = []
        self.saved_frames: int | None = None  # frames in the files (None: not written yet)

    def start(self, run: RunView) -> None:
        """Write the topology, its coordinates those of the start."""
        self.trajectory = Trajectory(*self.paths, run.positions, keep_frames=None)

    def report(self, run, step_report) -> None:
        self.trajectory.append(run.positions)
        self.strain.append(run.strain)

    def save(self) -> None:
        """Write the files, unless they hold every frame already (the final checkpoint wrote them)."""
        if self.saved_frames != len(self.strain):
            self.trajectory.save()
            save_npy(self.folder / TRAJECTORY_STRAIN_FILE, np.array(self.strain))
            self.saved_frames = len(self.strain)

    def checkpoint(self):
        self.save()
        return {"frames": len(self.trajectory.frames)}, {"trajectory_strain": np.array(self.strain)}

    def resume(self, meta, arrays) -> list[str]:
        self.trajectory, notes = Trajectory.resume(*self.paths, meta["frames"])
        self.strain = list(arrays["trajectory_strain"])
        return notes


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
        for name, event in run.events.items():
            if name not in self.seen:
                self.seen.add(name)
                mode = f", mode n = {event['mode']}" if "mode" in event else ""
                self.bar.write(f"  {name.replace('_', ' ')} at strain {event['strain']:.5f}{mode}")

    def close(self) -> None:
        self.bar.close()


def checked(condition: bool, message: str) -> None:
    """Raise a one-line ParameterError (a resume that cannot continue) unless ``condition``."""
    if not condition:
        raise ParameterError(message)

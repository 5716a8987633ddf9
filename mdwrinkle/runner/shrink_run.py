"""The run: the shrink of the inner chain, step by step, with events and reporters.

The paper's numerical experiment (section "Second Generation Wrinkling"):
from the stress-free circular start (plus seeded noise) the inner rest
length a2 shrinks, and the rings follow it.  *How* they follow is the
protocol (``protocol.kind``, a :class:`~mdwrinkle.protocols.stepper.Stepper`):
quasi-static minimization after each shrink step, overdamped dynamics at a
finite rate, or the paper's conjugate gradients.  The run owns the rest, the
same for every protocol:

* the schedule: step ``k`` brings the rings to strain ``k * delta``
  (``protocol.delta``) up to ``max_strain`` or the breakdown;
* the symmetry-breaking kicks (``noise.symmetry_breaking = "kick"``, for the
  protocols that relax to minima; see :mod:`mdwrinkle.protocols.quasistatic.stepper`);
* the events (:class:`~mdwrinkle.detect.events.EventDetector`, after every step);
* the reporters (:mod:`mdwrinkle.runner.reporters`): observables, spectra,
  trajectory, progress, and the user's in OpenMM's shape
  (:mod:`mdwrinkle.runner.openmm_reporters`); they see the run as a
  :class:`~mdwrinkle.runner.view.RunView` (:class:`ShrinkRunView`), never as
  this object, and the loop alone decides when each of them reports;
* the checkpoints: the loop writes one every ``protocol.checkpoint_every``
  steps, at the step where the run finishes, when a signal stops it, when it
  fails and when a call ends early, each reporter's part in it
  (:meth:`~mdwrinkle.runner.reporters.Reporter.checkpoint`);
* the summary (:class:`~mdwrinkle.runner.summary.RunSummary`).

Run folder (README "Outputs"; the files' names: :mod:`mdwrinkle.runner.folder`).
A rerun into the same folder resumes from the last checkpoint (checking every
output against it) and ends with the same events and final state as an
uninterrupted run; it refuses to resume under different parameters.
"""

from __future__ import annotations

import math
import os
import platform as _platform
import signal
import threading
import time
from pathlib import Path
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from mdwrinkle import __version__
from mdwrinkle.errors import (FolderLocked, Interrupted, MdwrinkleError, ParameterError, RunFailure,
                              describe_os_error)
from mdwrinkle.detect.events import EventDetector, broken
from mdwrinkle.model.engine import Engine
from mdwrinkle.model.geometry import initial_positions, seeded_noise, split_chains
from mdwrinkle.model.openmm_system import get_platform
from mdwrinkle.runner.files import save_npz, write_json
from mdwrinkle.config.schema import SystemParameters
from mdwrinkle.runner.reporters import (
    ObservablesReporter,
    ProgressReporter,
    Reporter,
    SpectraReporter,
    TrajectoryReporter,
    next_multiple,
)
from mdwrinkle.runner.checks import (after_run_warnings, before_run_warnings, check_before_run,
                                     check_state, insanity)
from mdwrinkle.runner.folder import FINAL_STATE_FILE, PARAMETERS_FILE, RUN_LOCK, SUMMARY_FILE, RunFolder
from mdwrinkle.runner.untrusted import check_checkpoint_meta, read_json
from mdwrinkle.util.folder_lock import FolderLock
from mdwrinkle.detect.spectra import StateSpectra, dominant_mode
from mdwrinkle.protocols.registry import get_protocol, make_stepper
from mdwrinkle.protocols.stepper import StepReport
from mdwrinkle.runner.summary import PATTERN_EVENTS, EventBrief, RunSummary
from mdwrinkle.runner.openmm_reporters import ReporterList
from mdwrinkle.util import stop_flag

#: Relative slack of the step count: ``max_strain / delta`` computed in floating
#: point may fall just below the integer it should be.
STEP_COUNT_SLACK = 1e-12


def number_of_steps(system: SystemParameters) -> int:
    """Steps from zero strain to ``max_strain``: the largest ``k`` with ``k delta <= max_strain``."""
    p = system.protocol
    steps = int(math.floor(p.max_strain / p.delta * (1.0 + STEP_COUNT_SLACK)))
    while steps > 0 and steps * p.delta > p.max_strain * (1.0 + STEP_COUNT_SLACK):
        steps -= 1
    return steps


def kick_every(system: SystemParameters) -> int:
    """Steps between two kicks: ``kick_interval / delta``, at least one."""
    return max(1, int(round(system.noise.kick_interval / system.protocol.delta)))


def versions() -> dict[str, str | bool | None]:
    """Versions of mdwrinkle (and its git commit in a source checkout, else None) and of the
    libraries a result depends on."""
    import mdtraj
    import openmm
    import scipy

    from mdwrinkle.version import git_commit

    git = git_commit()
    return {"mdwrinkle": __version__,
            "git_commit": None if git is None else git["commit"],
            "git_modified": None if git is None else git["modified"],
            "openmm": openmm.__version__, "numpy": np.__version__,
            "scipy": scipy.__version__, "mdtraj": mdtraj.__version__,
            "python": _platform.python_version()}


def symmetry_breaking(system: SystemParameters, default: str = "kick") -> str:
    """``noise.symmetry_breaking`` with ``"auto"`` resolved to the protocol's ``default``
    (:attr:`~mdwrinkle.protocols.stepper.Stepper.default_symmetry_breaking`)."""
    chosen = system.noise.symmetry_breaking
    return default if chosen == "auto" else chosen


def conventions(system: SystemParameters, takes_kicks: bool = True,
                default_breaking: str = "kick") -> dict[str, str]:
    """Which reading of the two ambiguities of the paper a result uses, the protocol, and
    the terms of ``[model.extra]`` added to Eq. (sim)."""
    breaking = symmetry_breaking(system, default_breaking) if takes_kicks else (
        f"temperature (kT = {system.noise.temperature:g}) and the initial noise")
    return {
        "V_pairing": "equation: V1 on the outer chain 1, V2 on the inner chain 2 (swap V1 and V2 "
                     "in the system file for the text's reading)",
        "bending": system.model.bending,
        "protocol": system.protocol.kind,
        "symmetry_breaking": breaking,
        "extra_terms": ", ".join(system.model.extra.names) or "none (Eq. sim alone)",
    }


def linear_prediction(system: SystemParameters) -> dict[str, Any]:
    """The linear-stability onset of the circular state (``mdwrinkle.theory.stability``, imported
    here: the run module itself loads no theory)."""
    from mdwrinkle.theory.stability import linear_onset

    onset = linear_onset(system.model, max_strain=system.protocol.max_strain)
    return {"onset_strain": onset.onset_strain, "mode": onset.mode}


def check_same_version(folder: RunFolder) -> None:
    """Refuse to resume a run begun under another version of mdwrinkle (its
    ``parameters.json`` ``versions.mdwrinkle``): the two halves of the run would come from
    two codes, and its files would name only one.  The documented choice:
    refuse, in one line naming both versions; the git commit of a source checkout is not
    compared (a development tree changes it at every commit).

    Raises
    ------
    ParameterError
        Another version, or a ``parameters.json`` without one.
    """
    saved = read_json(folder / PARAMETERS_FILE).get("versions")
    began = saved.get("mdwrinkle") if isinstance(saved, dict) else None
    if began != __version__:
        raise ParameterError(
            f"{folder.path}: holds a run begun under mdwrinkle {began!r}, this is {__version__!r}; "
            "refusing to resume across versions (the run would mix two codes). Finish it with "
            f"mdwrinkle {began!r}, use another run folder, or start afresh (overwrite=True).")


class ShrinkRun:
    """A shrink run writing into ``folder``.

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
    lock : FolderLock, optional
        The folder's lock (:meth:`~mdwrinkle.runner.folder.RunFolder.lock`), held by
        the caller around this run (the command line holds it around the run and its
        figures); without it the run takes the lock itself, from here to the end of
        :meth:`run`.  The lock is not re-entrant: a second ``ShrinkRun`` on a folder
        while another holds it, in any thread, is refused (FolderLocked).

    Attributes
    ----------
    stepper : Stepper
        The protocol; the one owner of the positions and of a2.
    detector : EventDetector
    step : int
        Steps done; the state is at strain ``step * delta`` (``currentStep``, OpenMM's name).
    reporters : mdwrinkle.runner.openmm_reporters.ReporterList
        The run's own reporters (observables, spectra, trajectory); append your
        own, in OpenMM's shape (``describeNextReport(run)``, ``report(run,
        state)``), before :meth:`run` (docs/api.md); ``run`` is then :attr:`view`.
    view : ShrinkRunView
        The run as every reporter sees it (:class:`~mdwrinkle.runner.view.RunView`).
    first_generation, second_generation, breakdown : EventBrief or None
        The events so far (strain, mode, ...).
    summary : RunSummary or None
        What the run reached, once :meth:`run` has returned (``summary.json``).
    warnings : list of str
        Why the run may show no wrinkle (:mod:`mdwrinkle.runner.checks`).

    Examples
    --------
    >>> run = ShrinkRun(default_system().replace(model={"J": 0.05}), "runs/j005")  # doctest: +SKIP
    >>> run.reporters.append(my_reporter)           # doctest: +SKIP
    >>> run.run()                                   # doctest: +SKIP
    >>> run.first_generation.strain                 # doctest: +SKIP
    """

    summary: RunSummary | None = None

    def __init__(self, system: SystemParameters, folder: str | Path, overwrite: bool = False,
                 progress: bool = False, lock: FolderLock | None = None):
        get_platform(system.protocol.platform)  # fail before any work
        check_before_run(system)  # [model.extra] against [model]
        get_protocol(system.protocol.kind).check_before_work(system)
        run_folder = RunFolder(folder)
        # one run per folder: held from here to the end of run() (FolderLocked names a holder)
        self._own_lock = lock is None
        if lock is None:
            lock = run_folder.lock().acquire()
        elif not (lock.held and os.path.samefile(lock.folder, run_folder.path)
                  and lock.name == RUN_LOCK):
            raise ValueError(f"ShrinkRun(lock=...): not the held lock of {run_folder.path}")
        self._folder_lock = lock
        try:
            self._open(system, folder, overwrite, progress)
        except BaseException:
            self._release_lock()
            raise

    def _release_lock(self) -> None:
        if self._own_lock:
            self._folder_lock.release()

    def close(self) -> None:
        """Release the folder's lock held since this run was made, without running it
        (a run that is not run holds its folder until it is closed or collected;
        :meth:`run` releases it when it returns); also at the end of ``with``."""
        self._release_lock()

    def __enter__(self) -> "ShrinkRun":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        lock = getattr(self, "_folder_lock", None)
        if lock is not None and getattr(self, "_own_lock", False):
            try:
                lock.release()
            except Exception:  # pragma: no cover - at interpreter shutdown
                pass

    def _open(self, system: SystemParameters, folder: str | Path, overwrite: bool,
              progress: bool) -> None:
        self.system = system
        self.folder = RunFolder(folder)
        self.folder.check_members()  # no output, lock or checkpoint is followed as a link
        self.progress = progress
        self.n_steps = number_of_steps(system)
        checkpoint = None if overwrite else self.folder.load_checkpoint(system)
        model = system.model
        start = initial_positions(model) + seeded_noise(2 * model.N, system.noise.amplitude,
                                                        system.noise.seed, draw=0)
        self.stepper = make_stepper(system, start)
        self.kick_every = (kick_every(system) if self.stepper.takes_kicks and symmetry_breaking(
            system, self.stepper.default_symmetry_breaking) == "kick" else None)
        self.detector = EventDetector(system)
        self.view = ShrinkRunView(self)
        self.reporters = ReporterList(self.view, self.make_reporters())
        self.step, self.status, self.message, self.finished = 0, "running", "", False
        self.resume_notes: list[str] = []
        self._spectra: StateSpectra | None = None
        self._spectra_of: np.ndarray | None = None  # the positions whose spectra those are
        self.started_fresh = checkpoint is None
        self._checkpoint_stamp = self._stamp() if checkpoint is not None else None
        if checkpoint is None:
            # an earlier run's files never mix with this one's; a user's are never removed
            self.folder.clear_outputs(overwrite)
            self.folder.write_parameters(system, versions())
            for reporter in self.reporters:
                reporter.start(self.view)
        else:
            self._resume(*checkpoint)
        self.prediction = linear_prediction(system)
        self.warnings = before_run_warnings(system, self.prediction)

    def make_reporters(self) -> list[Reporter]:
        """The reporters of every run (a progress bar is added by :meth:`run`)."""
        p, folder = self.system.protocol, self.folder.path
        self.observables = ObservablesReporter(folder, p.report_every)
        self.spectra = SpectraReporter(folder, p.report_every, self.system.model.N)
        self.trajectory = TrajectoryReporter(folder, p.trajectory_every)
        return [self.observables, self.spectra, self.trajectory]

    @property
    def currentStep(self) -> int:  # noqa: N802 - OpenMM's name, for reporters written for it
        """Steps done (:attr:`step`), as OpenMM's ``Simulation.currentStep``."""
        return self.step

    def _event(self, name: str) -> EventBrief | None:
        return EventBrief.of(self.detector.events.get(name), name in PATTERN_EVENTS)

    @property
    def first_generation(self) -> EventBrief | None:
        """The first generation of wrinkles (strain, mode, ...), or None before it."""
        return self._event("first_generation")

    @property
    def second_generation(self) -> EventBrief | None:
        """The second generation, or None."""
        return self._event("second_generation")

    @property
    def breakdown(self) -> EventBrief | None:
        """The breakdown (chains crossing), or None."""
        return self._event("breakdown")

    def strain_of(self, step: int) -> float:
        """Strain of the run's step ``step``."""
        return step * self.system.protocol.delta

    def state_spectra(self) -> StateSpectra:
        """Both chains' spectra of the state now held, computed once for all reporters
        (on a read-only copy of the positions: a reporter cannot change the run
        through it)."""
        if self._spectra is None or self._spectra_of is not self.stepper.positions:
            self._spectra_of = self.stepper.positions
            self._spectra = StateSpectra(read_only(self.stepper.positions))
        return self._spectra

    # ------------------------------------------------------------ checkpoints
    def write_checkpoint(self) -> None:
        """Save everything needed to continue bit for bit (atomic): the run's step and
        status, the detector's and the stepper's state, and each reporter's part
        (:meth:`~mdwrinkle.runner.reporters.Reporter.checkpoint`, under its name).
        The loop calls it (:meth:`run`); no reporter does."""
        detector_meta, arrays = self.detector.state()
        reporters = {}
        for reporter in self.reporters:
            meta, more = reporter.checkpoint()
            reporters[reporter.name] = meta
            arrays.update(more)
        arrays.update({f"stepper_{k}": v for k, v in self.stepper.state().items()})
        meta = {"step": self.step, "status": self.status, "message": self.message,
                "finished": self.finished, "detector": detector_meta, "reporters": reporters}
        self.folder.save_checkpoint(meta, arrays)
        self._checkpoint_stamp = self._stamp()

    def _stamp(self) -> tuple[int, int, int] | None:
        """Which checkpoint file the folder holds (inode, time, size), None if none."""
        try:
            info = os.lstat(self.folder.checkpoint_path)
        except FileNotFoundError:
            return None
        return info.st_ino, info.st_mtime_ns, info.st_size

    def _resume(self, meta: dict, arrays: dict[str, np.ndarray]) -> None:
        """Continue from a checkpoint read back (a run folder is untrusted input,
        :mod:`mdwrinkle.runner.untrusted`): its meta's types and ranges, the package
        version it was begun under (:func:`check_same_version`), then every part of it;
        whatever else is wrong with it is one line (ParameterError), never a traceback."""
        path = self.folder.checkpoint_path
        check_checkpoint_meta(meta, self.n_steps, str(path))
        check_same_version(self.folder)
        try:
            self._restore(meta, arrays)
        except ParameterError:
            raise
        except (KeyError, IndexError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise ParameterError(f"{path}: damaged or of another version ({type(exc).__name__}: "
                                 f"{exc}); use another run folder, or start afresh "
                                 "(overwrite=True)") from None

    def _restore(self, meta: dict, arrays: dict[str, np.ndarray]) -> None:
        self.step, self.status = meta["step"], meta["status"]
        self.message, self.finished = meta["message"], meta["finished"]
        self.detector.restore(meta["detector"], arrays)
        prefix = "stepper_"
        self.stepper.restore({k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)})
        for reporter in self.reporters:
            self.resume_notes += reporter.resume(meta["reporters"].get(reporter.name, {}), arrays)

    def start_at(self, step: int, positions: np.ndarray, previous: np.ndarray | None = None,
                 events: dict[str, tuple[dict, np.ndarray]] | None = None) -> None:
        """Place a fresh run at ``step`` holding ``positions`` (what-if studies, benchmarks).

        The zero-strain start is skipped; ``events`` ``{name: (record, positions)}``
        count as fired already (a record needs at least ``mode`` for a first generation).
        """
        strain = self.strain_of(step)
        self.stepper.place(positions, strain, previous)
        self.step, self.started_fresh = int(step), False
        for name, (record, where) in (events or {}).items():
            self.detector.record(name, where, strain, step, self.system.model.a2_at(strain))
            self.detector.events[name].update(record)
            if name == "first_generation":
                self.detector.band_edge = int(record.get("band_lowest_mode", record["mode"]))

    # ------------------------------------------------------------ one step
    def _kick(self, step: int) -> np.ndarray | None:
        if self.kick_every is None or step % self.kick_every:
            return None
        return seeded_noise(2 * self.system.model.N, self.system.noise.kick_amplitude,
                            self.system.noise.seed, draw=step)

    def _record_growing_mode(self, before: np.ndarray) -> None:
        """Add the mode that went unstable (if the protocol can tell) to the first generation."""
        event = self.detector.events["first_generation"]
        soft = self.stepper.growing_mode(before)
        event["growing_mode"] = event["mode"] if soft is None else soft.mode
        event["growing_eigenvalue"] = None if soft is None else soft.eigenvalue

    def _diverged_through_crossing(self, before: np.ndarray, message: str) -> list[str] | None:
        """A failed step whose state has crossed chains is the breakdown, not a failure.

        When the circle goes unstable with little bending stiffness (e.g. the
        zigzag of the "neighbor" definition at small J), L-BFGS can run
        through the crossing into a singular state where it cannot converge.
        If the state it stopped in has crossed chains, the breakdown is
        recorded there (and the first generation at the same step if it had
        not fired, its mode the growing mode) and the run ends: a failed
        relaxation cannot be continued, whatever ``stop_at_breakdown`` says.
        Returns the events that fired, or None if the chains do not cross.
        """
        failed = self.stepper.failed_positions()
        if insanity(failed, self.system) is not None or broken(failed) is None:
            return None  # a meaningless state is never an event
        strain, a2 = self.strain_of(self.step), self.system.model.a2_at(self.strain_of(self.step))
        fired = []
        if "first_generation" not in self.detector.events:
            self.detector.record("first_generation", failed, strain, self.step, a2,
                                 dominant_mode(split_chains(failed)[0])[0], relaxation="diverged")
            self._record_growing_mode(before)
            event = self.detector.events["first_generation"]
            event["mode"] = event["growing_mode"]
            fired.append("first_generation")
        self.detector.record("breakdown", failed, strain, self.step, a2, relaxation="diverged")
        fired.append("breakdown")
        self.stepper.recover()
        self.finished, self.status = True, "breakdown"
        self.message = f"the relaxation of this step diverged through the chains crossing ({message})"
        return fired

    # ------------------------------------------------------------ the loop
    def run(self, max_steps: int | None = None,
            on_step: Callable[[int], None] | None = None) -> dict[str, Any]:
        """Shrink until ``max_strain`` (or breakdown); returns the summary as a dict.

        ``max_steps`` stops this call after that many steps with a checkpoint
        (as an interruption would), for tests and for splitting long runs.
        The folder's lock is held until this call returns (taken again if an
        earlier call released it, refused if another run holds it meanwhile).
        """
        if self._own_lock and not self._folder_lock.held:
            self._folder_lock.acquire()  # taken again: the folder must still be this run's
            if self._stamp() != self._checkpoint_stamp:
                self._folder_lock.release()
                raise FolderLocked(f"{self.folder.path}: written by another run since this "
                                   "one's last call; make a new ShrinkRun to resume from the "
                                   "folder as it is")
        elif not self._folder_lock.held:
            raise FolderLocked(f"{self.folder.path}: the lock handed to this run was released; "
                               "hold it around the whole run")
        try:
            return self._run(max_steps, on_step)
        finally:
            self._release_lock()

    def _run(self, max_steps: int | None, on_step: Callable[[int], None] | None) -> dict[str, Any]:
        started = time.perf_counter()
        view = self.view
        reporters = list(self.reporters)
        if self.progress:
            reporters.append(ProgressReporter(self.n_steps, self.step))
        due = {id(r): r.next_report(self.step) for r in reporters}  # asked before any report
        stop = GracefulStop()
        if self.started_fresh and self.step == 0 and self.observables.rows == 0:
            try:
                self.stepper.settle()
            except stop_flag.StopRequested:  # nothing done yet: no checkpoint, a rerun starts afresh
                stop.restore()
                signum = signal.SIGTERM if stop.signum is None else stop.signum
                raise Interrupted(signum, f"{GracefulStop.SIGNALS[signum]} before step 1: nothing "
                                          "to keep; rerun the same command to start again") from None
            except BaseException:
                stop.restore()
                raise
            for reporter in reporters:
                if reporter.on_events:
                    reporter.report(view, None)
        last = self.n_steps if max_steps is None else min(self.n_steps, self.step + max_steps)
        p = self.system.protocol
        checkpoint_due = next_multiple(self.step, p.checkpoint_every)
        try:
            while not self.finished and self.step < last:
                self.step += 1
                before = self.stepper.positions  # replaced by the stepper, never changed in place
                report: StepReport | None = None
                try:
                    report = self.stepper.advance(self.strain_of(self.step), self._kick(self.step))
                    check_state(self.stepper.positions, self.system, self.stepper.strain)
                    fired = self.detector.detect(self.stepper.positions, self.stepper.strain,
                                                 self.step, self.stepper.a2,
                                                 outer_spectrum=self.state_spectra().analysis("outer"))
                    if "first_generation" in fired:
                        self._record_growing_mode(before)
                except RunFailure as exc:
                    fired = self._diverged_through_crossing(before, str(exc))
                    if fired is None:
                        if exc.step_report is not None:  # what the failed step cost
                            self.observables.report(view, exc.step_report)
                        raise
                    self.write_checkpoint()  # the state is the last good one: nothing to report
                    break
                if "breakdown" in fired and p.stop_at_breakdown:
                    self.finished, self.status = True, "breakdown"
                if self.step >= self.n_steps and not self.finished:
                    self.finished, self.status = True, "completed"
                for reporter in reporters:
                    if ((fired and reporter.on_events) or self.step >= due[id(reporter)]
                            or (self.finished and reporter.on_finish)):
                        reporter.report(view, report)
                        due[id(reporter)] = reporter.next_report(self.step)
                if self.step >= checkpoint_due or self.finished:  # a rerun finds the finished state
                    self.write_checkpoint()
                    checkpoint_due = next_multiple(self.step, p.checkpoint_every)
                if on_step is not None:
                    on_step(self.step)
                if stop.signum is not None and not self.finished:
                    self.write_checkpoint()
                    self.finish(time.perf_counter() - started)
                    raise Interrupted(stop.signum, f"{stop.name} at step {self.step}: checkpoint "
                                                   "written; rerun the same command to resume")
        except stop_flag.StopRequested:
            # a signal during a long step (mdwrinkle.util.stop_flag): the stepper still holds
            # the last completed step (its engine a whole number of time steps past it)
            self.step -= 1
            self.write_checkpoint()
            self.finish(time.perf_counter() - started)
            signum = signal.SIGTERM if stop.signum is None else stop.signum
            raise Interrupted(signum, f"{GracefulStop.SIGNALS[signum]} at step {self.step}, during "
                                      f"step {self.step + 1}: checkpoint written; rerun the same "
                                      "command to resume") from None
        except MdwrinkleError as exc:
            self.finished, self.status, self.message = True, "failed", str(exc)
            self.write_checkpoint()
            self.finish(time.perf_counter() - started)
            raise RunFailure(f"step {self.step} (strain {self.strain_of(self.step):.6g}): {exc}") from exc
        except OSError as exc:  # disk full, file-size limit: the last checkpoint stands
            raise RunFailure(f"{describe_os_error(exc)} (at step {self.step}; the outputs up to "
                             "the last checkpoint are kept: rerun the same command to resume "
                             "once the cause is fixed)") from exc
        finally:
            stop.restore()
            for reporter in reporters[len(self.reporters):]:
                reporter.close()
        if not self.finished:
            self.write_checkpoint()
        return self.finish(time.perf_counter() - started).to_json()

    def finish(self, seconds: float) -> RunSummary:
        """Write the final state and the summary (:data:`~mdwrinkle.runner.folder.FINAL_STATE_FILE`,
        :data:`~mdwrinkle.runner.folder.SUMMARY_FILE`), also for an unfinished or failed run."""
        events = self.detector.events
        stepper = self.stepper
        save_npz(self.folder / FINAL_STATE_FILE, positions=stepper.positions, a2=stepper.a2,
                 strain=stepper.strain, step=self.step,
                 **{f"{k}_positions": v for k, v in self.detector.positions.items()},
                 **{f"{k}_a2": events[k]["a2"] for k in events})
        for reporter in self.reporters:
            reporter.save()
        summary = RunSummary.from_events(
            events, status=self.status, message=self.message, finished=self.finished,
            steps=self.step, final_strain=stepper.strain, linear_stability=self.prediction,
            stepper={**stepper.describe(), "kick_every_steps": self.kick_every},
            conventions=conventions(self.system, stepper.takes_kicks,
                                    stepper.default_symmetry_breaking),
            parameters=self.system.to_dict(), versions=versions(),
            wall_seconds_this_call=seconds, resume_notes=self.resume_notes,
            warnings=self.warnings + after_run_warnings(
                self.system, self.prediction, self.status, "first_generation" in events),
        )
        write_json(self.folder / SUMMARY_FILE, summary.to_json())
        self.summary = summary
        return summary


def read_only(value: Any) -> Any:
    """``value`` as a reporter may see it: mappings as read-only proxies, lists as
    tuples, arrays as read-only copies (their flag cannot make the run's writable),
    all the way down; numbers and strings as they are."""
    if isinstance(value, np.ndarray):
        copy = value.copy()
        copy.flags.writeable = False
        return copy
    if isinstance(value, Mapping):
        return MappingProxyType({k: read_only(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return tuple(read_only(v) for v in value)
    return value


class ShrinkRunView:
    """The :class:`~mdwrinkle.runner.view.RunView` of a :class:`ShrinkRun`: what its
    reporters see of it, read live from the run (its stepper, detector and folder).

    Parameters
    ----------
    run : ShrinkRun
    """

    __slots__ = ("_run",)

    def __init__(self, run: ShrinkRun):
        self._run = run

    @property
    def step(self) -> int:
        """Steps done (:attr:`ShrinkRun.step`)."""
        return self._run.step

    @property
    def currentStep(self) -> int:  # noqa: N802 - OpenMM's name, for reporters written for it
        """:attr:`step`, as OpenMM's ``Simulation.currentStep``."""
        return self._run.step

    @property
    def strain(self) -> float:
        """The stepper's strain (:attr:`~mdwrinkle.protocols.stepper.Stepper.strain`)."""
        return self._run.stepper.strain

    @property
    def a2(self) -> float:
        """The stepper's rest length of the inner springs."""
        return self._run.stepper.a2

    @property
    def time(self) -> float:
        """finite_rate: the stepper's time since zero strain; nan for the other protocols."""
        return getattr(self._run.stepper, "time", float("nan"))

    @property
    def positions(self) -> np.ndarray:
        """The stepper's positions, as a read-only copy: a reporter writing into them
        gets a ValueError, and cannot change the run."""
        return read_only(self._run.stepper.positions)

    @property
    def system(self) -> SystemParameters:
        """The run's parameters."""
        return self._run.system

    @property
    def folder(self) -> Path:
        """The run folder's path."""
        return self._run.folder.path

    @property
    def events(self) -> Mapping[str, Mapping[str, Any]]:
        """The detector's records of the events so far (read only, each record too)."""
        return read_only(self._run.detector.events)

    @property
    def engine(self) -> Engine:
        """The stepper's engine, the run's one."""
        return self._run.stepper.engine

    def energy_terms(self) -> dict[str, float]:
        """The stepper's energy by term of Eq. (sim) at its state."""
        return self._run.stepper.energy_terms()

    def state_spectra(self) -> StateSpectra:
        """Both chains' spectra of the state (:meth:`ShrinkRun.state_spectra`)."""
        return self._run.state_spectra()


class GracefulStop:
    """SIGINT and SIGTERM during a run's loop: the first one stops the run at the end
    of the step under way (a checkpoint, then :class:`~mdwrinkle.errors.Interrupted`),
    or, where that step is a long engine call, within about a second by leaving it
    (:mod:`mdwrinkle.util.stop_flag`: the checkpoint is then of the step before);
    a second one at once.

    Installed only in the main thread and not over a signal that is ignored (a
    sweep's worker processes ignore SIGINT: their parent stops them); the
    previous handlers come back with :meth:`restore`.
    """

    SIGNALS = {signal.SIGINT: "interrupted (Ctrl-C)", signal.SIGTERM: "terminated (SIGTERM)"}

    def __init__(self):
        self.signum: int | None = None
        self.previous: dict[int, Any] = {}
        if threading.current_thread() is not threading.main_thread():
            return
        for signum in self.SIGNALS:
            handler = signal.getsignal(signum)
            if handler is not signal.SIG_IGN:
                self.previous[signum] = signal.signal(signum, self._handle)

    @property
    def name(self) -> str:
        return self.SIGNALS.get(self.signum, "stopped")

    def _handle(self, signum, frame) -> None:
        if self.signum is not None:
            raise Interrupted(signum, f"{self.SIGNALS[signum]} again: stopped at once; the last "
                                      "checkpoint stands, rerun the same command to resume")
        self.signum = signum
        stop_flag.request_stop()

    def restore(self) -> None:
        for signum, handler in self.previous.items():
            signal.signal(signum, handler)
        self.previous = {}
        stop_flag.clear()


def run_shrink(system: SystemParameters, folder: str | Path, **options) -> dict[str, Any]:
    """Run (or resume) a shrink into ``folder`` holding its lock (one run per folder);
    returns the summary dict."""
    run_options = {k: options.pop(k) for k in ("max_steps", "on_step") if k in options}
    with RunFolder(folder).lock() as lock:
        return ShrinkRun(system, folder, lock=lock, **options).run(**run_options)

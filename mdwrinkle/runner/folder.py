"""The run folder: where it is, what parameters it holds, its checkpoint.

Every check that can refuse a run happens here, before any work: ``--out``
that is a file or not writable, a ``parameters.json`` that is damaged or of
other parameters, a ``checkpoint.npz`` that is damaged.  Each refusal is one
line (:class:`~mdwrinkle.errors.ParameterError`) naming the file.

One run per folder: ``mdwrinkle run`` and ``mdwrinkle plot`` hold the
folder's lock (:meth:`RunFolder.lock`, :data:`RUN_LOCK`) while they work; a
second one is refused in one line naming the holder's PID.  A run that
starts afresh (``--overwrite``, or a folder without a checkpoint) first
removes the outputs of any earlier run (:meth:`RunFolder.clear_outputs`,
the checkpoint first), so old and new files never mix, and a start killed
midway is simply started again.

The names of the folder's files are defined here and nowhere else
(:data:`PARAMETERS_FILE`, ... :data:`RUN_LOCK`, :data:`PLOTS`): the reporters
that write them, the summary, the results reader, the figures and the
commands import them.  This module imports no numerical library at module
level, so that a command line reads the names at no cost.
"""

from __future__ import annotations

import json
import os
import shutil
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

from mdwrinkle.errors import ParameterError
from mdwrinkle.util.atomic_files import write_json
from mdwrinkle.util.folder_lock import FolderLock, folder_lock

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from mdwrinkle.config.schema import SystemParameters

# ------------------------------------------------------------ the folder's files
#: The parameters and versions of the run (written at a fresh start).
PARAMETERS_FILE = "parameters.json"
#: A row of observables per report (:class:`mdwrinkle.runner.reporters.ObservablesReporter`).
OBSERVABLES_FILE = "observables.csv"
#: Power spectra of both chains per report (:class:`mdwrinkle.runner.reporters.SpectraReporter`).
SPECTRA_FILE = "spectra.npz"
#: The frames (:class:`mdwrinkle.runner.reporters.TrajectoryReporter`), on :data:`TOPOLOGY_FILE`.
TRAJECTORY_FILE = "trajectory.dcd"
#: The topology of the frames: chain A outer, chain B inner.
TOPOLOGY_FILE = "topology.pdb"
#: The strain of each frame of :data:`TRAJECTORY_FILE`.
TRAJECTORY_STRAIN_FILE = "trajectory_strain.npy"
#: The last state and the state of each event, exact doubles.
FINAL_STATE_FILE = "final_state.npz"
#: What the run reached (:class:`mdwrinkle.runner.summary.RunSummary`).
SUMMARY_FILE = "summary.json"
#: Everything needed to continue bit for bit (:meth:`RunFolder.save_checkpoint`).
CHECKPOINT_FILE = "checkpoint.npz"
#: The lock of a run folder (``mdwrinkle run``, ``mdwrinkle plot``: :meth:`RunFolder.lock`).
RUN_LOCK = "run.lock"
#: The figures' folder (all of it is the run's).
PLOTS = "plots"

#: The files a run writes into its folder (README "Outputs"), in the order a fresh
#: start removes them: the checkpoint first, so that a start killed while
#: clearing leaves no checkpoint to resume from, only leftovers to clear again.
RUN_OUTPUTS = (CHECKPOINT_FILE, SUMMARY_FILE, PARAMETERS_FILE, OBSERVABLES_FILE, SPECTRA_FILE,
               TRAJECTORY_FILE, TOPOLOGY_FILE, TRAJECTORY_STRAIN_FILE, FINAL_STATE_FILE)

#: Advice at the end of every refusal to resume.
START_AFRESH = "use another run folder, or start afresh (overwrite=True)"


class RunFolder:
    """A run's folder (created if missing).

    Parameters
    ----------
    path : path
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        if self.path.exists() and not self.path.is_dir():
            raise ParameterError(f"{self.path}: is a file, not a folder; accepted: a run folder")
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise ParameterError(f"{self.path}: cannot create the run folder ({exc.strerror})") from None
        if not os.access(self.path, os.W_OK | os.X_OK):
            raise ParameterError(f"{self.path}: the run folder is not writable")
        self.parameters_path = self.path / PARAMETERS_FILE
        self.checkpoint_path = self.path / CHECKPOINT_FILE

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def lock(self) -> FolderLock:
        """The folder's lock (:class:`mdwrinkle.util.folder_lock.FolderLock`: ``with``, or
        ``acquire``/``release``); FolderLocked, naming the holder, if another
        process holds it."""
        return folder_lock(self.path, RUN_LOCK,
                           advice="one run per folder: wait until it has ended, or use another run folder",
                           reentrant=True)

    def clear_outputs(self) -> None:
        """Remove every output of an earlier run (:data:`RUN_OUTPUTS`, :data:`PLOTS` and
        temporary files left by a killed writer); other files are not touched."""
        for name in RUN_OUTPUTS:
            (self.path / name).unlink(missing_ok=True)
        if (self.path / PLOTS).is_dir():
            shutil.rmtree(self.path / PLOTS)
        for name in RUN_OUTPUTS:
            for leftover in self.path.glob(f".{name}.*.tmp*"):
                leftover.unlink(missing_ok=True)

    # ------------------------------------------------------------ parameters
    def write_parameters(self, system: SystemParameters, versions: dict[str, str]) -> None:
        write_json(self.parameters_path, {"parameters": system.to_dict(), "versions": versions})

    def saved_parameters(self) -> dict[str, dict[str, Any]]:
        """The parameters of the run in the folder (:data:`PARAMETERS_FILE`)."""
        from mdwrinkle.runner.untrusted import read_json

        if not self.parameters_path.exists():
            raise ParameterError(f"{self.parameters_path}: missing next to a checkpoint; "
                                 f"{START_AFRESH}")
        try:
            data = read_json(self.parameters_path)  # bounded, nesting checked
        except ParameterError as exc:
            raise ParameterError(f"{exc}; {START_AFRESH}") from None
        saved = data.get("parameters") if isinstance(data, dict) else None
        if not (isinstance(saved, dict) and all(isinstance(v, dict) for v in saved.values())):
            raise ParameterError(f"{self.parameters_path}: not a parameters file of mdwrinkle; "
                                 f"{START_AFRESH}")
        return saved

    def check_parameters(self, system: SystemParameters) -> None:
        """Refuse to resume a run of other parameters (naming each difference)."""
        saved, wanted = self.saved_parameters(), system.to_dict()
        if saved != wanted:
            diffs = [f"{s}.{k}: {saved.get(s, {}).get(k)!r} in the folder, {v!r} now"
                     for s in wanted for k, v in wanted[s].items() if saved.get(s, {}).get(k) != v]
            diffs += [f"{s}: in the folder only" for s in saved if s not in wanted]
            raise ParameterError(f"{self.path}: holds a run with other parameters "
                                 f"({'; '.join(diffs)}); refusing to resume. {START_AFRESH}.")

    # ------------------------------------------------------------ checkpoint
    def load_checkpoint(self, system: SystemParameters) -> tuple[dict, dict[str, np.ndarray]] | None:
        """``(meta, arrays)`` of the folder's checkpoint, None if there is none.

        Refuses (one line) a checkpoint of other parameters, or a damaged one.
        """
        from mdwrinkle.runner.untrusted import parse_json, read_arrays

        if not self.checkpoint_path.exists():
            return None
        self.check_parameters(system)
        try:  # plain arrays only, bounded (mdwrinkle.runner.untrusted); the meta's values: ShrinkRun
            arrays = read_arrays(self.checkpoint_path, {})
            meta = parse_json(str(arrays.pop("meta")), str(self.checkpoint_path))
            meta["step"], meta["reporters"]  # noqa: B018 - a checkpoint of this version has both
        except ParameterError as exc:
            raise ParameterError(f"{exc}; {START_AFRESH}") from None
        except (zipfile.BadZipFile, OSError, ValueError, EOFError, KeyError, TypeError) as exc:
            raise ParameterError(f"{self.checkpoint_path}: damaged or of another version "
                                 f"({type(exc).__name__}: {exc}); {START_AFRESH}") from None
        return meta, arrays

    def save_checkpoint(self, meta: dict[str, Any], arrays: dict[str, np.ndarray]) -> None:
        """Write :data:`CHECKPOINT_FILE` (atomic): ``meta`` as JSON, and ``arrays``."""
        import numpy as np

        from mdwrinkle.runner.files import save_npz

        save_npz(self.checkpoint_path, meta=np.array(json.dumps(meta)), **arrays)

"""The run folder: where it is, what parameters it holds, its checkpoint, its manifest.

Every check that can refuse a run happens here, before any work: ``--out``
that is a file, not writable, inside the package or a source tree
(:func:`source_tree_refusal`), a ``parameters.json`` that is damaged or of
other parameters, a ``checkpoint.npz`` that is damaged.  Each refusal is one
line (:class:`~mdwrinkle.errors.ParameterError`) naming the file.

One run per folder: ``mdwrinkle run`` and ``mdwrinkle plot`` hold the
folder's lock (:meth:`RunFolder.lock`, :data:`RUN_LOCK`) while they work; a
second one is refused in one line naming the holder's PID, also in the same
process (another :class:`~mdwrinkle.runner.shrink_run.ShrinkRun`, another
thread: the lock is not re-entrant).

A run deletes and overwrites only what it wrote itself.  The folder's
manifest (:data:`MANIFEST_FILE`) names every output a run or ``plot`` made
there, written (atomically) before each is made.  A run that starts afresh
(``--overwrite``, or a folder without a checkpoint) first removes the outputs
the manifest names (:meth:`RunFolder.clear_outputs`, the checkpoint first),
so old and new files never mix and a start killed midway is simply started
again; nothing else is removed.  A folder holding anything that no manifest
names (a user's ``plots/thesis/fig1.svg``) is refused unless ``--overwrite``,
and even then it is kept; a file of a user's where an output would go is
never overwritten (:meth:`RunFolder.claim`).  No member is followed as a link
(:mod:`mdwrinkle.util.no_follow`).

The names of the folder's files are defined here and nowhere else
(:data:`PARAMETERS_FILE`, ... :data:`RUN_LOCK`, :data:`PLOTS`,
:data:`MANIFEST_FILE`): the reporters that write them, the summary, the
results reader, the figures and the commands import them.  This module
imports no numerical library at module level, so that a command line reads
the names at no cost.
"""

from __future__ import annotations

import contextlib
import fnmatch
import json
import os
import re
import stat
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any, Iterable

from mdwrinkle.errors import ParameterError, describe_os_error
from mdwrinkle.util.atomic_files import temporary_pattern, write_json
from mdwrinkle.util.folder_lock import FolderLock, folder_lock
from mdwrinkle.util.no_follow import open_member, read_member, refuse_link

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
#: The figures' folder (the figures in it are the run's, named in :data:`MANIFEST_FILE`).
PLOTS = "plots"
#: The outputs of the runs and figures made in the folder (``{"outputs": [names]}``,
#: relative to the folder): a fresh start removes these and nothing else.
MANIFEST_FILE = "manifest.json"
#: A sweep's lock of one of its points (:mod:`mdwrinkle.sweep` ``LOCK_FILE``).
SWEEP_POINT_LOCK = "sweep_point.lock"
#: A sweep's note of one of its points (:mod:`mdwrinkle.sweep` ``POINT_FILE``).
SWEEP_POINT_FILE = "sweep_point.json"
#: The package's own files beside a run's outputs: never a user's (a folder holding
#: them is not refused), never removed by a fresh start.
COMPANION_FILES = (MANIFEST_FILE, RUN_LOCK, SWEEP_POINT_LOCK, SWEEP_POINT_FILE)
#: The largest manifest, parameters file or summary read back (bytes).
JSON_BYTES = 16 * 2**20
#: What marks a source tree (a folder holding one of these is never a run folder).
SOURCE_MARKERS = ("pyproject.toml", "setup.py", "setup.cfg", ".git", "__init__.py")
#: The name of a figure (or any file a command writes into :data:`PLOTS`).
_FIGURE_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
#: The refined rerun of ``mdwrinkle run --verify``, itself a run folder with its own
#: manifest (:mod:`mdwrinkle.runner.verification`); the parent's manifest names it,
#: and a fresh start of the parent clears it through its own manifest.
VERIFICATION_FOLDER = "verify"

#: The files a run writes into its folder (README "Outputs"), in the order a fresh
#: start removes them: the checkpoint first, so that a start killed while
#: clearing leaves no checkpoint to resume from, only leftovers to clear again.
RUN_OUTPUTS = (CHECKPOINT_FILE, SUMMARY_FILE, PARAMETERS_FILE, OBSERVABLES_FILE, SPECTRA_FILE,
               TRAJECTORY_FILE, TOPOLOGY_FILE, TRAJECTORY_STRAIN_FILE, FINAL_STATE_FILE)

#: Advice at the end of every refusal to resume.
START_AFRESH = "use another run folder, or start afresh (overwrite=True)"


def is_output_name(name: str) -> bool:
    """Whether a manifest may name ``name``: one of :data:`RUN_OUTPUTS`, :data:`PLOTS`,
    :data:`VERIFICATION_FOLDER` (a nested run folder, with its own manifest), or ``plots/NAME`` (a plain file name).  Nothing else (no ``..``, no absolute
    path) is ever removed, whatever a manifest says."""
    if name in RUN_OUTPUTS or name in (PLOTS, VERIFICATION_FOLDER):
        return True
    folder, _, figure = name.partition("/")
    return folder == PLOTS and _FIGURE_NAME.fullmatch(figure) is not None


def source_tree_refusal(path: str | Path) -> str | None:
    """Why ``path`` may not be a run folder, or None: inside the installed package,
    inside the sources of mdwrinkle (a folder ``mdwrinkle`` with ``__init__.py`` beside
    a ``pyproject.toml``), or a folder holding a source tree's marker
    (:data:`SOURCE_MARKERS`).  A folder elsewhere in a clone (``runs/``, ignored by
    git, the default) is a run folder."""
    here = Path(os.path.abspath(path))
    resolved = here.resolve()
    package = Path(__file__).resolve().parent.parent
    for candidate in (here, resolved):
        if candidate == package or package in candidate.parents:
            return f"inside the installed package mdwrinkle ({package})"
    for marker in SOURCE_MARKERS:
        if os.path.lexists(resolved / marker):
            return f"a source tree (it holds {marker})"
    for folder in (resolved, *resolved.parents):
        if (folder.name == "mdwrinkle" and (folder / "__init__.py").exists()
                and (folder.parent / "pyproject.toml").exists()):
            return f"inside the sources of mdwrinkle ({folder})"
    return None


class RunFolder:
    """A run's folder (created if missing).

    Parameters
    ----------
    path : path
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        refusal = source_tree_refusal(self.path)
        if refusal is not None:
            raise ParameterError(f"{self.path}: {refusal}; accepted: a run folder outside "
                                 "the package and any source tree (e.g. runs/NAME)")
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
        self.manifest_path = self.path / MANIFEST_FILE
        self._outputs: set[str] | None = None

    def __truediv__(self, name: str) -> Path:
        return self.path / name

    def lock(self) -> FolderLock:
        """The folder's lock (:class:`mdwrinkle.util.folder_lock.FolderLock`: ``with``, or
        ``acquire``/``release``); FolderLocked, naming the holder, if another
        process, thread or run holds it (it is not re-entrant)."""
        return folder_lock(self.path, RUN_LOCK,
                           advice="one run per folder: wait until it has ended, or use another run folder")

    # ------------------------------------------------------------ the manifest
    def outputs(self) -> frozenset[str]:
        """The outputs the folder's manifest names (:data:`MANIFEST_FILE`).

        A folder of an earlier version, with a checkpoint but no manifest,
        adopts the run's files in it (:data:`RUN_OUTPUTS`, and the figures its
        ``summary.json`` lists), and its manifest is written.

        Raises
        ------
        ParameterError
            A manifest that is a link, damaged, or names anything but a run's outputs.
        """
        if self._outputs is None:
            names = self._read_manifest()
            if names is None:
                names = self._adopted()
                if names:
                    self._write_manifest(names)
            self._outputs = names
        return frozenset(self._outputs)

    def _read_manifest(self) -> set[str] | None:
        path = self.manifest_path
        try:
            data = json.loads(read_member(path, JSON_BYTES))
        except FileNotFoundError:
            return None
        except OSError as exc:
            raise ParameterError(f"{path}: unreadable ({describe_os_error(exc)})") from None
        except (ValueError, RecursionError) as exc:
            if isinstance(exc, ParameterError):
                raise
            raise ParameterError(f"{path}: damaged ({type(exc).__name__}); remove it only if "
                                 "no run's files are in the folder, or use another folder") from None
        names = data.get("outputs") if isinstance(data, dict) else None
        if not (isinstance(names, list)
                and all(isinstance(name, str) and is_output_name(name) for name in names)):
            raise ParameterError(f"{path}: not a manifest of mdwrinkle (a list of a run's "
                                 f"outputs: {', '.join(RUN_OUTPUTS)}, {PLOTS}/NAME); use "
                                 "another folder")
        return set(names)

    def _adopted(self) -> set[str]:
        """The outputs of a run of an earlier version (no manifest, but a checkpoint and
        a parameters file that mdwrinkle wrote), by their names."""
        try:
            written = json.loads(read_member(self.parameters_path, JSON_BYTES))
        except (OSError, ValueError, RecursionError):
            return set()
        versions = written.get("versions") if isinstance(written, dict) else None
        if not (os.path.lexists(self.checkpoint_path) and isinstance(versions, dict)
                and "mdwrinkle" in versions):
            return set()
        names = {name for name in RUN_OUTPUTS if os.path.lexists(self.path / name)}
        try:
            figures = json.loads(read_member(self.path / SUMMARY_FILE, JSON_BYTES)).get("plots")
        except (OSError, ValueError, RecursionError, AttributeError):
            figures = None
        if isinstance(figures, list):
            names |= {name for name in figures if isinstance(name, str) and "/" in name
                      and is_output_name(name)}
        return names

    def _write_manifest(self, names: Iterable[str]) -> None:
        write_json(self.manifest_path, {
            "manifest": "the outputs that mdwrinkle wrote in this folder: a fresh start "
                        "removes these and nothing else",
            "outputs": sorted(names)})

    def record(self, names: Iterable[str]) -> None:
        """Add ``names`` to the manifest (written atomically, before they are made)."""
        new = set(names) - self.outputs()
        if new:
            self._outputs |= new
            self._write_manifest(self._outputs)

    def claim(self, names: Iterable[str]) -> list[Path]:
        """The paths of the outputs ``names`` about to be written, recorded in the
        manifest: each is checked first (not a link; a file already there is one
        the manifest names, never a user's).

        Raises
        ------
        ParameterError
            The first name that is a link, or a file that no run wrote.
        """
        names, owned = list(names), self.outputs()
        for name in names:
            path = self.path / name
            refuse_link(path)
            if name not in owned and os.path.lexists(path):
                raise ParameterError(f"{path}: not written by a run (the folder's "
                                     f"{MANIFEST_FILE} does not name it); refusing to "
                                     "overwrite it: move it away, or use another folder")
        self.record(names)
        return [self.path / name for name in names]

    def figures_folder(self) -> Path:
        """:data:`PLOTS`, made (and recorded) if missing; refused if it is a link or a file."""
        plots = self.path / PLOTS
        refuse_link(plots)
        if not plots.exists():
            self.record([PLOTS])
            plots.mkdir()
        elif not plots.is_dir():
            raise ParameterError(f"{plots}: a file, not the figures' folder; move it away, or "
                                 "use another folder")
        return plots

    def check_members(self) -> None:
        """Refuse (one line) a symbolic link where any of the folder's files should be."""
        for name in (*RUN_OUTPUTS, *COMPANION_FILES, PLOTS):
            refuse_link(self.path / name)

    def foreign_members(self, limit: int | None = None) -> list[str]:
        """The files (and empty folders, ``name/``) under the folder that are neither an
        output its manifest names, nor a companion file (:data:`COMPANION_FILES`), nor
        a temporary file of one (left by a killed writer); relative names, sorted; the
        first ``limit`` only (the walk stops there)."""
        owned = self.outputs()
        ours = {name.rpartition("/")[2] for name in owned} | set(COMPANION_FILES)
        found: list[str] = []

        def walk(relative: str) -> None:
            with os.scandir(self.path / relative if relative else self.path) as entries:
                listed = sorted(entries, key=lambda e: e.name)
            if relative and not listed and relative not in owned:
                found.append(relative + "/")
            for entry in listed:
                if limit is not None and len(found) >= limit:
                    return
                name = f"{relative}/{entry.name}" if relative else entry.name
                if name == VERIFICATION_FOLDER and name in owned and entry.is_dir(follow_symlinks=False):
                    nested = RunFolder(self.path / name).foreign_members(
                        None if limit is None else limit - len(found))
                    found.extend(f"{name}/{member}" for member in nested)
                elif entry.is_dir(follow_symlinks=False):
                    walk(name)
                elif name in owned or (not relative and entry.name in COMPANION_FILES):
                    continue
                elif not any(fnmatch.fnmatchcase(entry.name, temporary_pattern(o)) for o in ours):
                    found.append(name)

        walk("")
        return found

    def clear_outputs(self, overwrite: bool = False) -> None:
        """Make way for a fresh start: remove the outputs the manifest names (the
        checkpoint first) and their temporary files; then the manifest names the
        outputs the run will write (:data:`RUN_OUTPUTS`).  Nothing else is touched.

        Raises
        ------
        ParameterError
            The folder holds anything no manifest names (unless ``overwrite``:
            then it is kept), or a file no run wrote where an output goes (even
            with ``overwrite``).
        """
        self.check_members()
        foreign = [] if overwrite else self.foreign_members(limit=1)
        if foreign:
            raise ParameterError(
                f"{self.path}: holds {foreign[0]}, which no run wrote (its "
                f"{MANIFEST_FILE} does not name it); refusing to start a run among files of "
                f"yours: use a new or empty folder, or start afresh (overwrite=True) "
                f"here anyway (only a run's own outputs are removed; {foreign[0]} is kept)")
        self.claim(RUN_OUTPUTS)  # refuses a user's file where an output goes
        owned = self.outputs()
        order = [*RUN_OUTPUTS, *sorted(owned - set(RUN_OUTPUTS) - {PLOTS, VERIFICATION_FOLDER})]
        for name in order:
            _remove(self.path / name)
        for name in owned:
            folder, _, base = name.rpartition("/")
            for leftover in (self.path / folder).glob(temporary_pattern(base)):
                _remove(leftover)
        if PLOTS in owned:
            with contextlib.suppress(OSError):  # only if empty: a user's files in it stay
                (self.path / PLOTS).rmdir()
        nested = self.path / VERIFICATION_FOLDER
        if VERIFICATION_FOLDER in owned and nested.is_dir() and not nested.is_symlink():
            RunFolder(nested).clear_outputs(overwrite)  # through its own manifest
            _remove(nested / MANIFEST_FILE)
            with contextlib.suppress(OSError):  # only if empty: a user's files in it stay
                nested.rmdir()
        self._outputs = set(RUN_OUTPUTS)
        self._write_manifest(self._outputs)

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

        if not os.path.lexists(self.checkpoint_path):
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


def _remove(path: Path) -> None:
    """Remove the file ``path`` of a run (a link itself, never what it points to); a
    missing one, or a folder, is left."""
    try:
        if not stat.S_ISDIR(os.lstat(path).st_mode):
            path.unlink()
    except FileNotFoundError:
        pass

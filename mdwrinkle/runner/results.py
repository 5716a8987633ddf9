"""A finished (or interrupted) run folder, read back for notebooks: :func:`load_run`.

>>> r = mdwrinkle.load_run("runs/default")                     # doctest: +SKIP
>>> r.first_generation.strain, r.first_generation.mode           # doctest: +SKIP
>>> r.observables.plot(x="strain", y="outer_amplitude", logy=True)  # doctest: +SKIP

Each file is read when its attribute is first used, and kept.  What every
file and column means: ``docs/outputs.md``.  A run folder is untrusted input
(:mod:`mdwrinkle.runner.untrusted`): every file is checked as it is read (size,
dtypes, dimensions, JSON types), and anything wrong is one line
(:class:`~mdwrinkle.errors.ParameterError`), never a traceback.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.folder import (FINAL_STATE_FILE, OBSERVABLES_FILE, SPECTRA_FILE, TOPOLOGY_FILE,
                                     TRAJECTORY_FILE, TRAJECTORY_STRAIN_FILE)
from mdwrinkle.runner.summary import EventBrief, RunSummary
from mdwrinkle.runner.untrusted import MAX_ARRAY_BYTES, read_array, read_arrays

if TYPE_CHECKING:  # pragma: no cover
    import mdtraj
    import pandas

    from mdwrinkle.config.schema import SystemParameters

__all__ = ["RunResult", "load_run"]


class RunResult:
    """The outputs of one run folder.

    Attributes
    ----------
    folder : Path
    summary : RunSummary
        ``summary.json`` (events, status, linear-stability prediction, ...).
    first_generation, second_generation, breakdown : EventBrief or None
        The events, from the summary, each with its ``look_resolution`` (and its
        ``numerical_uncertainty`` once verified); the first generation also its band's
        ``centroid`` and ``width``.
    verification : dict or None
        The shifts of ``mdwrinkle run --verify``.
    system : SystemParameters
        The parameters the run used.
    observables : pandas.DataFrame
        ``observables.csv``, one row per recorded state; the meaning and unit
        of each column in ``observables.attrs["meanings"]`` and ``["units"]``.
    spectra : dict of ndarray
        ``spectra.npz``: ``mode`` (modes), ``strain`` and ``step`` (rows),
        ``outer`` and ``inner`` (power, rows x modes).
    trajectory : mdtraj.Trajectory
        ``trajectory.dcd`` on ``topology.pdb`` (nm), with ``time`` set to the
        strain of each frame (also :attr:`frame_strain`).
    frame_strain : ndarray
        The strain of each trajectory frame.
    final_state : dict of ndarray
        ``final_state.npz``: ``positions`` (2N, 2) and ``a2`` of the last state
        and of each event (``first_generation_positions``, ...).
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        self.summary = RunSummary.read(self.folder)  # a one-line error if no run is there

    def __repr__(self) -> str:
        s = self.summary
        first = s.first_generation
        seen = "none" if first is None else f"s = {first.strain:.4g}" + (
            "" if first.look_resolution is None else f" ± {first.look_resolution:.2g}") + \
            f", n = {first.mode}"
        return (f"<RunResult {self.folder}: {s.status}, {s.steps} steps to s = "
                f"{s.final_strain:.4g}; first generation: {seen}>")

    # ------------------------------------------------------------ events
    @property
    def first_generation(self) -> EventBrief | None:
        return self.summary.first_generation

    @property
    def second_generation(self) -> EventBrief | None:
        return self.summary.second_generation

    @property
    def breakdown(self) -> EventBrief | None:
        return self.summary.breakdown

    @property
    def verification(self) -> dict[str, Any] | None:
        """``mdwrinkle run --verify``'s refined rerun: its settings and each event's shift
        (``summary.json`` ``verification``), or None if the run was not verified."""
        return self.summary.verification

    @functools.cached_property
    def system(self) -> "SystemParameters":
        from mdwrinkle.config.schema import system_from_dict

        return system_from_dict(self.summary.parameters)

    # ------------------------------------------------------------ files
    def _path(self, name: str) -> Path:
        path = self.folder / name
        if not path.is_file():
            raise ParameterError(f"{path}: missing from the run folder")
        return path

    @functools.cached_property
    def observables(self) -> "pandas.DataFrame":
        import pandas

        from mdwrinkle.runner.files import OBSERVABLE_COLUMNS, OBSERVABLE_UNITS

        path = self._path(OBSERVABLES_FILE)
        if path.stat().st_size > MAX_ARRAY_BYTES:
            raise ParameterError(f"{path}: {path.stat().st_size} bytes; accepted: at most "
                                 f"{MAX_ARRAY_BYTES}")
        try:
            frame = pandas.read_csv(path, comment="#")
        except (ValueError, UnicodeDecodeError, pandas.errors.ParserError,
                pandas.errors.EmptyDataError) as exc:
            raise ParameterError(f"{path}: damaged ({type(exc).__name__}: {exc})") from None
        wrong = [c for c in OBSERVABLE_COLUMNS if c in frame and frame[c].dtype.kind not in "biuf"]
        if list(frame.columns) != list(OBSERVABLE_COLUMNS) or wrong:
            raise ParameterError(f"{path}: " + (f"column {wrong[0]!r} holds no numbers" if wrong else
                                                "its columns are not this version's") +
                                 f"; accepted: the columns {list(OBSERVABLE_COLUMNS)}, numbers")
        frame.attrs["meanings"] = dict(OBSERVABLE_COLUMNS)
        frame.attrs["units"] = dict(OBSERVABLE_UNITS)
        return frame

    @functools.cached_property
    def spectra(self) -> dict[str, np.ndarray]:
        return read_arrays(self._path(SPECTRA_FILE))

    @functools.cached_property
    def final_state(self) -> dict[str, np.ndarray]:
        return read_arrays(self._path(FINAL_STATE_FILE))

    @functools.cached_property
    def frame_strain(self) -> np.ndarray:
        return read_array(self._path(TRAJECTORY_STRAIN_FILE))

    @functools.cached_property
    def trajectory(self) -> "mdtraj.Trajectory":
        import mdtraj

        from mdwrinkle.runner.files import ascii_name

        try:
            with ascii_name(self._path(TRAJECTORY_FILE)) as dcd:  # any path, non-ASCII too
                trajectory = mdtraj.load_dcd(dcd, top=str(self._path(TOPOLOGY_FILE)))
        except ParameterError:
            raise
        except Exception as exc:  # noqa: BLE001 - mdtraj raises IOError, ValueError, ... on damaged files
            raise ParameterError(f"{self.folder}: {TRAJECTORY_FILE} or {TOPOLOGY_FILE} unreadable "
                                 f"({type(exc).__name__}: {exc})") from None
        strain = self.frame_strain
        if len(strain) != trajectory.n_frames:
            raise ParameterError(f"{self.folder}: {TRAJECTORY_FILE} has {trajectory.n_frames} "
                                 f"frames, {TRAJECTORY_STRAIN_FILE} {len(strain)} strains (a run still "
                                 "being written, or a damaged folder)")
        trajectory.time = np.asarray(strain, dtype=float)
        return trajectory

    def as_dict(self) -> dict[str, Any]:
        """``summary.json`` as a dict."""
        return self.summary.to_json()


def load_run(folder: str | Path) -> RunResult:
    """The outputs of the run folder ``folder`` (see :class:`RunResult`).

    Raises
    ------
    ParameterError
        If the folder holds no ``summary.json`` or it is damaged.
    """
    return RunResult(folder)

"""``summary.json``: the typed record of a run, written by the run and read by everyone.

:class:`RunSummary` is the one definition of the file's layout; the command
line, the plots, the sweep table and ``analysis/`` read it with
:meth:`RunSummary.read` instead of parsing the JSON themselves.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.folder import SUMMARY_FILE

#: Events with a wrinkle pattern (they carry a mode).
PATTERN_EVENTS = ("first_generation", "second_generation")

#: The start of every warning of ``mdwrinkle run --verify`` (:mod:`mdwrinkle.runner.verification`).
VERIFY_WARNING_PREFIX = "--verify: "


@dataclass(frozen=True)
class EventBrief:
    """The headline of an event: its strain and its uncertainty, and for a wrinkle
    pattern its mode.

    ``growing_mode`` is the mode that went unstable where a protocol can tell
    (quasistatic: the softest Hessian eigenvector at the onset step), else
    ``mode``.  ``centroid`` and ``width`` (the first generation) are its band's
    power-weighted mean mode and standard deviation
    (:func:`mdwrinkle.detect.spectra.band_moments`): the band's position, where
    ``mode`` is its argmax.

    ``look_resolution`` is half the strain between the look at which the event's
    rule fired and the one before (the event lies in ``(strain - 2 look_resolution,
    strain]``; :mod:`mdwrinkle.detect.events`).  ``numerical_uncertainty`` is the
    size of the shift of ``strain`` in the refined rerun of ``mdwrinkle run --verify``
    (:mod:`mdwrinkle.runner.verification`: |refined strain - this strain|),
    None until verified or when the rerun has no such event.
    """

    strain: float
    mode: int | None = None
    growing_mode: int | None = None
    amplitude: float | None = None
    centroid: float | None = None
    width: float | None = None
    look_resolution: float | None = None
    numerical_uncertainty: float | None = None

    @classmethod
    def of(cls, record: dict | None, with_mode: bool) -> "EventBrief | None":
        if record is None:
            return None
        uncertainty = {"look_resolution": record.get("look_resolution"),
                       "numerical_uncertainty": record.get("numerical_uncertainty")}
        if not with_mode:
            return cls(strain=record["strain"], **uncertainty)
        return cls(strain=record["strain"], mode=record["mode"],
                   growing_mode=record.get("growing_mode", record["mode"]),
                   amplitude=record.get("amplitude"), centroid=record.get("band_centroid"),
                   width=record.get("band_width"), **uncertainty)

    def to_json(self) -> dict[str, Any]:
        return {k: v for k, v in dataclasses.asdict(self).items() if v is not None}


@dataclass(frozen=True)
class RunSummary:
    """What a run reached (``summary.json``).

    Attributes
    ----------
    status : str
        ``"running"`` (interrupted or stopped by ``max_steps``), ``"completed"``
        (reached ``max_strain``), ``"breakdown"`` (the chains crossed and the
        run stopped), ``"failed"`` (NaN, minimizer failure; ``message`` says).
    first_generation, second_generation, breakdown : EventBrief or None
    first_generation_life : float or None
        Strain from the first generation to the second (or to the breakdown
        when no second generation came first).
    events : dict
        Each event's full record (strain, step, a2, mode, amplitude,
        wavelength, defect, ...).
    stepper : dict
        The protocol's stated choices (tolerance, time step, ...).
    warnings : list of str
        What makes the run unable to show wrinkles (:mod:`mdwrinkle.runner.checks`).
    plots : list of str
        The figures drawn into ``plots/`` (names relative to the run folder),
        empty until they are drawn (:func:`record_plots`).
    verification : dict or None
        ``mdwrinkle run --verify``: the refined rerun's folder, its settings and
        each event's strain there and shift (:mod:`mdwrinkle.runner.verification`);
        None until verified.

    Every key, with its meaning: ``docs/outputs.md``; its JSON Schema:
    ``mdwrinkle/runner/summary.schema.json`` (:func:`schema`).
    """

    status: str
    message: str
    finished: bool
    steps: int
    final_strain: float
    first_generation: EventBrief | None
    second_generation: EventBrief | None
    breakdown: EventBrief | None
    first_generation_life: float | None
    events: dict[str, dict]
    linear_stability: dict[str, Any]
    stepper: dict[str, Any]
    conventions: dict[str, str]
    parameters: dict[str, dict[str, Any]]
    versions: dict[str, str]
    wall_seconds_this_call: float
    resume_notes: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    plots: list[str] = field(default_factory=list)
    verification: dict[str, Any] | None = None

    @classmethod
    def from_events(cls, events: dict[str, dict], **fields) -> "RunSummary":
        """Build the headlines from the events' records."""
        first, second, down = (events.get(k) for k in ("first_generation", "second_generation",
                                                         "breakdown"))
        life = None
        if first is not None:
            end = second if second is not None else down
            life = None if end is None else end["strain"] - first["strain"]
        return cls(first_generation=EventBrief.of(first, True),
                   second_generation=EventBrief.of(second, True),
                   breakdown=EventBrief.of(down, False), first_generation_life=life,
                   events=events, **fields)

    # ------------------------------------------------------------ JSON
    def to_json(self) -> dict[str, Any]:
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for name in ("first_generation", "second_generation", "breakdown"):
            data[name] = None if data[name] is None else data[name].to_json()
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> "RunSummary":
        try:
            values = {f.name: data[f.name] for f in dataclasses.fields(cls) if f.name in data}
            for name in ("first_generation", "second_generation", "breakdown"):
                brief = values.get(name)
                values[name] = None if brief is None else EventBrief(**brief)
            return cls(**values)
        except (KeyError, TypeError) as exc:
            raise ParameterError(f"{SUMMARY_FILE}: not a run summary ({exc})") from None

    @classmethod
    def read(cls, folder: str | Path) -> "RunSummary":
        """The summary of a run folder; a one-line error if it has none or it is damaged."""
        from mdwrinkle.runner.untrusted import check_summary, read_json

        path = Path(folder) / SUMMARY_FILE
        if not path.exists():
            raise ParameterError(f"{folder}: holds no {SUMMARY_FILE} (not a run folder?)")
        data = read_json(path)  # bounded, nesting checked (a run folder is untrusted input)
        if not isinstance(data, dict):
            raise ParameterError(f"{path}: not a run summary")
        return cls.from_json(check_summary(data, str(path)))

    def event(self, name: str) -> EventBrief | None:
        """The brief of event ``name`` (one of ``first_generation``, ``second_generation``, ``breakdown``)."""
        return getattr(self, name)


def record_plots(folder: str | Path, paths) -> None:
    """Note in ``folder/summary.json`` the figures just drawn (``plots``, names relative to
    the folder); the rest of the file is unchanged."""
    from mdwrinkle.util.atomic_files import write_json

    folder = Path(folder)
    data = RunSummary.read(folder).to_json()
    data["plots"] = sorted(Path(p).resolve().relative_to(folder.resolve()).as_posix()
                           for p in paths)
    write_json(folder / SUMMARY_FILE, data)


#: The JSON Schema of summary.json (package data).
SCHEMA_FILE = Path(__file__).resolve().parent / "summary.schema.json"


def schema() -> dict[str, Any]:
    """The JSON Schema (draft 2020-12) that every ``summary.json`` satisfies."""
    return json.loads(SCHEMA_FILE.read_text())

"""Parameters of the model, the shrink protocol and the symmetry-breaking noise.

A system is described by a TOML file with four tables, ``[model]``,
``[protocol]``, ``[noise]`` and ``[events]``.  A key a file leaves out takes
the value of the packaged default system (``mdwrinkle/systems/default.toml``,
:func:`load_system`), so an empty file is the default system; the dataclass
defaults below (the literal Fig. 5 model, quasi-static) serve code that
builds the dataclasses directly.  Values are validated
before any work starts: unknown keys, wrong types and out-of-range values raise
:class:`~mdwrinkle.errors.ParameterError` with a message that names the key and
what it accepts.

Units are the paper's dimensionless ones (OpenMM carries them as nm and kJ/mol,
one to one).  The initial rest lengths make the circular start stress-free
(section "Second Generation Wrinkling" of the paper)::

    a1   = 2 (R0 + a3) sin(pi / N)     outer chain (chain 1)
    a2_0 = 2 R0 sin(pi / N)            inner chain (chain 2) at zero strain

and the strain of the inner chain is ``s = 1 - a2 / a2_0``.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from mdwrinkle.config.fields import (CONSTANT, CONSTANT_OR_ZERO, INT32_MAX, LENGTH, MAX_STEPS, NON_NEGATIVE,
                                     POSITIVE, UNIT_OPEN, CheckedOnBuild, accepted_words, check,
                                     coerce, finite, integer_at_least, one_of, param, sub_table)
from mdwrinkle.config.limits import check_memory
from mdwrinkle.config.text_files import decode_utf8
from mdwrinkle.errors import ParameterError
from mdwrinkle.model.terms.registry import parameters_of, term_names
from mdwrinkle.protocols.registry import get_protocol, protocol_kinds

#: Accepted values of ``model.bending``: the literal reading of the paper
#: (normal to the line joining a particle's two neighbours, a 4-body term) and
#: the bond-normal variant (3-body).
BENDING_DEFINITIONS = ("neighbor", "bond")

#: Accepted values of ``noise.symmetry_breaking`` (see mdwrinkle.runner.shrink_run).
SYMMETRY_BREAKING = ("auto", "kick", "initial")

#: Accepted values of ``events.detector`` (mdwrinkle.detect.events).
DETECTORS = ("amplitude", "prominence")

#: Accepted values of ``protocol.engine`` (mdwrinkle.model.engine): one OpenMM context
#: per run, or the NumPy reference that validates it.
ENGINES = ("openmm", "reference")

# ------------------------------------------------------------------ the extra terms
class ExtraTerms:
    """``[model.extra]``: terms added to Eq. (sim), one sub-table each (absent = off).

    The sub-tables it accepts are the terms of the registry
    (:mod:`mdwrinkle.model.terms.registry`, a term registered at run time
    included); each is built and checked by its parameters dataclass.  Frozen
    and hashable, as the dataclasses of the tables; ``extra.NAME`` is the
    term's parameters, or None when a registered term is off.

    Parameters
    ----------
    **terms
        ``NAME=`` a parameters instance, a mapping of its keys, or None (off).

    Raises
    ------
    ParameterError
        A name the registry does not hold (naming the accepted ones), or a bad key or value.
    """

    section: ClassVar[str] = "model.extra"
    __slots__ = ("_terms",)

    def __init__(self, **terms: Any):
        accepted = term_names()
        unknown = sorted(set(terms) - set(accepted))
        if unknown:
            raise ParameterError(f"{self.section}.{unknown[0]}: unknown key; accepted keys: "
                                 f"{', '.join(accepted)}")
        built = {name: sub_table(parameters_of(name), optional=True)(f"{self.section}.{name}", value)
                 for name, value in terms.items()}
        object.__setattr__(self, "_terms", tuple((name, built[name]) for name in accepted
                                                 if built.get(name) is not None))

    @classmethod
    def build(cls, name: str, value: Any) -> "ExtraTerms":
        """The builder of ``model.extra`` for :func:`~mdwrinkle.config.fields.coerce`."""
        if isinstance(value, cls):
            return value
        if not isinstance(value, Mapping):
            raise ParameterError(f"{name}: expected a table, got {type(value).__name__} {value!r}")
        return cls(**value)

    def __getattr__(self, name: str):
        if name.startswith("_"):
            raise AttributeError(name)
        for term, values in self._terms:
            if term == name:
                return values
        if name in term_names():
            return None
        raise AttributeError(f"{self.section}.{name}: unknown term; accepted: {', '.join(term_names())}")

    def __setattr__(self, name, value):
        raise dataclasses.FrozenInstanceError(f"cannot assign to field {name!r}")

    def __eq__(self, other) -> bool:
        return isinstance(other, ExtraTerms) and self._terms == other._terms

    def __hash__(self) -> int:
        return hash(self._terms)

    def __repr__(self) -> str:
        return f"ExtraTerms({', '.join(f'{name}={values!r}' for name, values in self._terms)})"

    def __deepcopy__(self, memo) -> "ExtraTerms":
        return self  # immutable

    def __reduce__(self):
        return (_extra_terms_from_table, (self.table(),))

    @property
    def names(self) -> tuple[str, ...]:
        """The terms switched on, in registry order."""
        return tuple(name for name, _ in self._terms)

    def items(self) -> tuple[tuple[str, Any], ...]:
        """``(name, parameters)`` of the terms switched on, in registry order."""
        return self._terms

    def table(self) -> dict[str, dict[str, Any]]:
        """The sub-tables of the terms switched on, as plain dicts (a system file's)."""
        return {name: dataclasses.asdict(values) for name, values in self._terms}


def _extra_terms_from_table(table: Mapping[str, Any]) -> ExtraTerms:
    """Rebuild an :class:`ExtraTerms` (pickling)."""
    return ExtraTerms(**table)


# ------------------------------------------------------------------ the dataclasses
@dataclass(frozen=True)
class ModelParameters(CheckedOnBuild):
    """The two-ring model of Eq. (sim).

    Chain 1 is the outer chain (the stiff strip, carrying the bending term J and
    the springs V1), chain 2 the inner chain (the shrinking membrane, springs
    V2); the N rungs i-i carry V3.  ``V1`` and ``V2`` follow the equation's
    pairing (V_j with chain j); the paper's text pairs them the other way round
    ("V1 and V2 ... of the inner and outer chains, respectively"), which a
    system file obtains by swapping the two numbers.
    """

    section: ClassVar[str] = "model"

    N: int = param(200, integer_at_least(4), "particles per chain")
    R0: float = param(15.0, LENGTH, "radius of the inner ring at the stress-free start")
    a3: float = param(0.3, LENGTH, "rest length of the rungs (membrane thickness)")
    J: float = param(0.5, CONSTANT_OR_ZERO, "bending constant of the outer chain")
    V1: float = param(50.0, CONSTANT, "spring constant of the outer chain (chain 1)")
    V2: float = param(2.0, CONSTANT, "spring constant of the inner chain (chain 2)")
    V3: float = param(30.0, CONSTANT, "spring constant of the rungs")
    bending: str = param(
        "neighbor",
        one_of(BENDING_DEFINITIONS),
        "normal of particle i: 'neighbor' = normal to r_{i+1} - r_{i-1} (4-body, the "
        "paper's wording); 'bond' = normal of bond i (3-body)",
    )
    extra: ExtraTerms = field(default_factory=ExtraTerms, metadata={
        "table": ExtraTerms.build,
        "accepted": lambda: f"a table of sub-tables {', '.join(term_names())}",
        "doc": "terms added to Eq. (sim) as OpenMM forces (mdwrinkle.model.terms)"})

    def __post_init__(self):
        super().__post_init__()
        for _, values in self.extra.items():  # the checks that need the rest of [model]
            check_with = getattr(values, "check_with", None)
            if check_with is not None:
                check_with(self)

    @property
    def a1(self) -> float:
        """Rest length of the outer springs, stress-free on the start circle."""
        return 2.0 * (self.R0 + self.a3) * math.sin(math.pi / self.N)

    @property
    def a2_0(self) -> float:
        """Rest length of the inner springs at zero strain."""
        return 2.0 * self.R0 * math.sin(math.pi / self.N)

    def a2_at(self, strain: float) -> float:
        """Inner rest length at strain ``s = 1 - a2/a2_0``."""
        return self.a2_0 * (1.0 - strain)


@dataclass(frozen=True, init=False)
class ProtocolParameters(CheckedOnBuild):
    """How a2 shrinks and how the rings follow it: the keys of ``[protocol]``.

    The run advances in steps of ``delta`` of strain; after each step it
    looks for events and records what its reporters ask for.  What happens
    within a step is the protocol ``kind`` (:mod:`mdwrinkle.protocols`): the
    keys below are common to every protocol; each protocol declares its own in
    its options dataclass (:attr:`mdwrinkle.protocols.protocol.Protocol.options`),
    read as :attr:`options` (``system.protocol.options.ftol``; also
    ``system.protocol.ftol``).  The table takes the keys of every registered
    protocol, so that one system file can switch ``kind`` (``--set
    protocol.kind=paper_cg``); the keys of the protocols that do not run are
    validated and kept, never read.

    Parameters
    ----------
    **values
        The keys of the table (common and any protocol's); the rest take their
        defaults.
    """

    section: ClassVar[str] = "protocol"

    kind: str = param(
        "quasistatic", one_of(protocol_kinds),
        "how the rings follow the shrink: a registered protocol (mdwrinkle.protocols; docs/protocols.md)",
    )
    delta: float = param(
        0.0, check(float, "a finite number with 0 <= value < 1 (0: the protocol's default)",
                   lambda v: finite(v) and 0 <= v < 1),
        "strain per step of the run (quasistatic, paper_cg: the shrink step of a2 relative to "
        "a2_0; finite_rate: the strain between two looks at the rings, independent of dt); "
        "0 = the protocol's default (its default_delta: 1e-5 quasistatic and paper_cg, "
        "5e-4 finite_rate)",
    )
    max_strain: float = param(0.2, UNIT_OPEN, "stop at this strain s = 1 - a2/a2_0")
    report_every: int = param(
        100, integer_at_least(1), "record observables every this many steps")
    trajectory_every: int = param(
        1000, integer_at_least(1), "write a DCD frame every this many steps")
    checkpoint_every: int = param(
        2000, integer_at_least(1), "write a checkpoint every this many steps")
    platform: str = param(
        "Reference", check(str, "the name of an installed OpenMM platform"),
        "OpenMM platform: Reference, CPU, CUDA or OpenCL (which is fastest where: "
        "analysis/BENCHMARK.md)",
    )
    engine: str = param(
        "openmm", one_of(ENGINES),
        "where every protocol takes its energies and forces: 'openmm' (one OpenMM context on "
        "protocol.platform) or 'reference' (the NumPy reference of Eq. sim, its validator)",
    )
    stop_at_breakdown: bool = param(
        True, check(bool, "true or false"), "stop when the inner chain crosses the outer chain"
    )
    #: The options of every registered protocol, ``((kind, options), ...)``, in registry order.
    option_sets: tuple = field(default=(), init=False, repr=False, metadata={"internal": True})

    def __init__(self, **values: Any):
        common = {f.name: f for f in dataclasses.fields(self) if not f.metadata.get("internal")}
        for name, spec in common.items():
            object.__setattr__(self, name, coerce(self.section, spec, values.get(name, spec.default)))
        sets, known = [], set(common)
        for kind in protocol_kinds():
            options = get_protocol(kind).options
            names = {f.name for f in dataclasses.fields(options)}
            known |= names
            sets.append((kind, options(**{k: v for k, v in values.items() if k in names})))
        unknown = sorted(set(values) - known)
        if unknown:
            raise ParameterError(f"protocol.{unknown[0]}: unknown key; accepted keys: "
                                 f"{', '.join(protocol_keys())}")
        object.__setattr__(self, "option_sets", tuple(sets))
        object.__setattr__(self, "_option_values", {spec.name: value for spec, value in option_items(self)})
        if self.delta == 0:  # the protocol's default (frozen: set once, here)
            object.__setattr__(self, "delta", get_protocol(self.kind).default_delta)

    @property
    def options(self):
        """The options of the protocol that runs (its :attr:`~mdwrinkle.protocols.protocol.Protocol.options`)."""
        return dict(self.option_sets)[self.kind]

    def options_of(self, kind: str):
        """The options of protocol ``kind`` (kept even when another protocol runs)."""
        return dict(self.option_sets)[kind]

    def __getattr__(self, name: str):
        # a protocol's own key read on the table, e.g. ``system.protocol.ftol``: the running
        # protocol's options first, then the others' (:func:`option_items`, flattened once)
        values = self.__dict__.get("_option_values", {})
        if name in values:
            return values[name]
        raise AttributeError(f"'ProtocolParameters' object has no attribute {name!r}")

    def table(self) -> dict[str, Any]:
        """The flat ``[protocol]`` table: the common keys, then the running protocol's, then the
        other protocols' (each key once)."""
        flat = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if not f.metadata.get("internal")}
        for spec, value in option_items(self):
            flat.setdefault(spec.name, value)
        return flat


def option_items(protocol: ProtocolParameters):
    """``(field, value)`` of every protocol's options, the running protocol's first."""
    seen = set()
    for _, options in sorted(protocol.option_sets, key=lambda pair: pair[0] != protocol.kind):
        for spec in dataclasses.fields(options):
            if spec.name not in seen:
                seen.add(spec.name)
                yield spec, getattr(options, spec.name)


def table_fields(values) -> dict[str, dataclasses.Field]:
    """The keys of a table's dataclass, by name, as a system file writes them (for
    ``[protocol]``: the common keys, then every protocol's)."""
    specs = {f.name: f for f in dataclasses.fields(values) if not f.metadata.get("internal")}
    if isinstance(values, ProtocolParameters):
        for spec, _ in option_items(values):
            specs.setdefault(spec.name, spec)
    return specs


def protocol_keys() -> list[str]:
    """Every key ``[protocol]`` accepts: the common ones and each registered protocol's."""
    names = [f.name for f in dataclasses.fields(ProtocolParameters) if not f.metadata.get("internal")]
    for kind in protocol_kinds():
        names += [f.name for f in dataclasses.fields(get_protocol(kind).options) if f.name not in names]
    return names


@dataclass(frozen=True)
class NoiseParameters(CheckedOnBuild):
    """Seeded in-plane perturbation that breaks the circular symmetry."""

    section: ClassVar[str] = "noise"

    amplitude: float = param(1e-6, NON_NEGATIVE, "RMS in-plane displacement of each particle")
    temperature: float = param(
        1.6667e-16, NON_NEGATIVE,
        "finite_rate: kT of the overdamped Langevin noise sqrt(2 kT dt) per coordinate per step "
        "(the default is RMS 1e-9 per step at dt = 0.003: round-off, independent of dt)",
    )
    seed: int = param(
        0, check(int, f"an integer >= 0 and <= {INT32_MAX - 1} (OpenMM's seed is a 32-bit "
                       "int, and it gets seed + 1)", lambda v: 0 <= v <= INT32_MAX - 1),
        "random seed")
    kick_amplitude: float = param(
        3e-4, NON_NEGATIVE,
        "RMS displacement per particle of each symmetry-breaking kick (symmetry_breaking = 'kick')",
    )
    kick_interval: float = param(
        1e-3, POSITIVE, "strain between two kicks (at least one step)"
    )
    symmetry_breaking: str = param(
        "auto",
        one_of(SYMMETRY_BREAKING),
        "'kick': add a seeded random kick (kick_amplitude) every kick_interval "
        "of strain, so the run leaves an unstable branch promptly; 'initial': noise only "
        "at the start (the paper's round-off); 'auto': the protocol's own choice (quasistatic: "
        "'kick'; paper_cg: 'initial', as the paper)",
    )


@dataclass(frozen=True)
class EventParameters(CheckedOnBuild):
    """Thresholds of the event detectors (mdwrinkle.detect.events)."""

    section: ClassVar[str] = "events"

    onset_fraction: float = param(
        0.01, POSITIVE,
        "first generation: the dominant shape mode's amplitude exceeds this fraction of a3",
    )
    mode_gap: float = param(
        0.2, UNIT_OPEN,
        "second generation: a peak at n <= (1 - mode_gap) n1 (n1: the first generation's band)",
    )
    band_floor: float = param(
        0.1, UNIT_OPEN,
        "the first generation's band: the modes around its peak, at its onset, whose amplitude "
        "is at least this fraction of the peak's; n1 of mode_gap is the band's lowest mode",
    )
    crossing_window: int = param(
        0, integer_at_least(0),
        "chain crossing test compares segments whose indices differ by at most this; "
        "0: every pair (a collapsed ring can meet itself across)",
    )
    detector: str = param(
        "amplitude",
        one_of(DETECTORS),
        "onsets: 'amplitude' (the dominant mode's amplitude above onset_fraction a3) or "
        "'prominence' (the paper's 'sudden appearance of pronounced peaks': the dominant mode's "
        "power over the median shape-mode power above prominence, and risen by rise_factor in "
        "each of the last rise_reports intervals of rise_interval strain)",
    )
    prominence: float = param(
        1e3, POSITIVE,
        "detector 'prominence': the dominant shape mode's power over the median power of the "
        "shape modes (n >= 2) must exceed this",
    )
    rise_factor: float = param(
        3.0, check(float, "a finite number > 1", lambda v: finite(v) and v > 1),
        "detector 'prominence': the peak's power must have grown by at least this factor in "
        "each of the last rise_reports intervals",
    )
    rise_reports: int = param(
        4, integer_at_least(1),
        "detector 'prominence': how many consecutive intervals of rise_interval the rise must last",
    )
    prominence_from: float = param(
        0.01, NON_NEGATIVE,
        "detector 'prominence': looks for onsets from this strain on (paper_cg's relaxation of "
        "the initial noise sweeps growing, prominent peaks through the spectrum in the first "
        "0.005 .. 0.01 of strain)",
    )
    rise_interval: float = param(
        1e-3, POSITIVE,
        "detector 'prominence': the strain of one interval (one report of a paper-sized run: "
        "100 steps of delta = 1e-5); at least one step",
    )


@dataclass(frozen=True)
class SystemParameters:
    """A whole system: model, protocol, noise and events (the tables of a system file)."""

    model: ModelParameters = field(default_factory=ModelParameters)
    protocol: ProtocolParameters = field(default_factory=ProtocolParameters)
    noise: NoiseParameters = field(default_factory=NoiseParameters)
    events: EventParameters = field(default_factory=EventParameters)

    def __post_init__(self):
        for name, cls in SECTIONS.items():
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f"{name}: expected {cls.__name__}, got "
                                     f"{type(getattr(self, name)).__name__}")
        strain_left = 1.0 - self.protocol.max_strain
        if self.model.a2_at(self.protocol.max_strain) <= 0 or strain_left <= 0:
            raise ParameterError(
                "protocol.max_strain: the shrink would make a2 <= 0; accepted: 0 < max_strain < 1"
            )
        if self.protocol.delta > self.protocol.max_strain:
            raise ParameterError(
                f"protocol.delta: got {self.protocol.delta!r}, larger than protocol.max_strain = "
                f"{self.protocol.max_strain!r} (the run would do no step); accepted: "
                "0 < delta <= max_strain"
            )
        if self.protocol.max_strain / self.protocol.delta > MAX_STEPS:
            raise ParameterError(
                f"protocol.delta: got {self.protocol.delta!r}, which makes max_strain / delta = "
                f"{self.protocol.max_strain / self.protocol.delta:.3g} steps; accepted: "
                f"delta >= max_strain / {MAX_STEPS} (2^63 - 1 steps at most)"
            )
        check_memory(self)

    def to_dict(self) -> dict[str, dict[str, Any]]:
        """The parameters as nested plain dicts (the tables of a system file)."""
        return {name: table_of(getattr(self, name)) for name in SECTIONS}

    def replace(self, **changes: Mapping[str, Any]) -> "SystemParameters":
        """A copy with some keys changed, e.g. ``replace(model={"J": 1.0})``; validated."""
        merged = self.to_dict()
        for section, values in changes.items():
            if section not in SECTIONS:
                raise ParameterError(f"{section}: unknown table; accepted: {', '.join(SECTIONS)}")
            merged[section].update(values)
        return system_from_dict(merged)


def table_of(values) -> dict[str, Any]:
    """One table's dataclass as the plain dict a system file holds (:meth:`ProtocolParameters.table`
    for ``[protocol]``)."""
    if isinstance(values, ProtocolParameters):
        return values.table()
    return plain_table(dataclasses.asdict(values))


def plain_table(table: dict[str, Any]) -> dict[str, Any]:
    """``table`` without the keys whose value is None (the extra terms that are off), so
    that it reads back as a system file (TOML has no null)."""
    return {key: plain_table(value.table() if isinstance(value, ExtraTerms) else value)
            if isinstance(value, (dict, ExtraTerms)) else value
            for key, value in table.items() if value is not None}


SECTIONS: dict[str, type] = {
    "model": ModelParameters,
    "protocol": ProtocolParameters,
    "noise": NoiseParameters,
    "events": EventParameters,
}


# ------------------------------------------------------------------ building them
def section_from_dict(section: str, values: Mapping[str, Any]):
    """Build one table's dataclass from a mapping, validating every key."""
    cls = SECTIONS[section]
    if not isinstance(values, Mapping):
        raise ParameterError(f"{section}: expected a table, got {type(values).__name__}")
    if cls is ProtocolParameters:  # the common keys and every protocol's: its own check
        return cls(**values)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ParameterError(
            f"{section}.{unknown[0]}: unknown key; accepted keys: {', '.join(fields)}"
        )
    return cls(**{k: coerce(section, fields[k], v) for k, v in values.items()})


def system_from_dict(data: Mapping[str, Any]) -> SystemParameters:
    """Build and validate a :class:`SystemParameters` from nested mappings."""
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ParameterError(f"{unknown[0]}: unknown table; accepted: {', '.join(SECTIONS)}")
    return SystemParameters(
        **{name: section_from_dict(name, data.get(name, {})) for name in SECTIONS}
    )


#: The largest system file read (bytes): a system file is a few hundred bytes.
MAX_SYSTEM_FILE_BYTES = 2**20


def read_tables(path: str | Path) -> dict[str, Any]:
    """The raw tables of a TOML file (nothing validated, nothing filled in).

    Raises
    ------
    ParameterError
        If the file is missing, is a folder, cannot be read or is not valid
        TOML (the message starts with the path).
    """
    path = Path(path)
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_SYSTEM_FILE_BYTES + 1)  # never read unbounded
        if len(raw) > MAX_SYSTEM_FILE_BYTES:
            raise ParameterError(f"{path}: more than {MAX_SYSTEM_FILE_BYTES} bytes; accepted: a "
                                 f"system file (TOML) of at most {MAX_SYSTEM_FILE_BYTES} bytes")
        return tomllib.loads(decode_utf8(raw, path, "a system file (TOML)"))
    except RecursionError:
        raise ParameterError(f"{path}: nested too deeply; accepted: a system file (TOML) of "
                             "tables of keys") from None
    except FileNotFoundError:
        raise ParameterError(f"{path}: no such system file") from None
    except IsADirectoryError:
        raise ParameterError(f"{path}: is a folder; accepted: a system file (TOML)") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise ParameterError(f"{path}: cannot read the system file ({exc.strerror or exc})") from None


def over_defaults(data: Mapping[str, Any]) -> dict[str, Any]:
    """The tables of a system file laid over those of the packaged default system.

    Table by table, a key the file sets replaces the default file's, and a
    key it leaves out keeps the default file's value (and a key neither file
    sets, the dataclass default).  What is not a table is kept as the file has
    it, for :func:`system_from_dict` to refuse.
    """
    merged: dict[str, Any] = {k: dict(v) if isinstance(v, Mapping) else v
                              for k, v in read_tables(DEFAULT_SYSTEM).items()}
    for name, values in data.items():
        if isinstance(values, Mapping) and isinstance(merged.get(name), dict):
            merged[name].update(values)
        else:
            merged[name] = values
    return merged


def load_system(path: str | Path) -> SystemParameters:
    """Read a system file (TOML) and validate it.

    One source of defaults: a key the file leaves out takes the value of the
    packaged default system (:data:`DEFAULT_SYSTEM`,
    ``mdwrinkle/systems/default.toml``), so a file holding only ``[model]
    J = 0.05`` is the default system with J = 0.05.  (The dataclass defaults
    of :class:`ModelParameters` etc. fill only what that file itself leaves
    out; code that builds the dataclasses directly gets them, a file never
    does.)  ``mdwrinkle show FILE`` prints the complete resolved system.

    Raises
    ------
    ParameterError
        If the file is missing, is a folder, cannot be read, is not valid
        TOML, or holds a bad key or value (the message starts with the path).
    """
    data = read_tables(path)
    try:
        return system_from_dict(over_defaults(data))
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc}") from None


#: Folder of the parameter sets that ship with the project's source (fig5.toml,
#: ...); only in a source checkout.
SYSTEMS_DIR = Path(__file__).resolve().parents[2] / "systems"

#: The system ``mdwrinkle run`` and ``mdwrinkle stability`` use when none is
#: given: package data (``mdwrinkle/systems/default.toml``), found through
#: :mod:`importlib.resources`, so a wheel install reads the same file as a
#: source checkout.
DEFAULT_SYSTEM = Path(str(importlib.resources.files("mdwrinkle") / "systems" / "default.toml"))


def default_system() -> SystemParameters:
    """The packaged default system (:data:`DEFAULT_SYSTEM`), validated."""
    try:
        return system_from_dict(read_tables(DEFAULT_SYSTEM))
    except ParameterError as exc:
        raise ParameterError(f"{DEFAULT_SYSTEM}: {exc}") from None


def describe_parameters() -> str:
    """A plain-text table of every key, the value a system file gets when it leaves the key
    out (the packaged default system's), accepted values and meaning."""
    defaults = default_system()
    lines = []
    for section in SECTIONS:
        lines.append(f"[{section}]")
        table = getattr(defaults, section)
        values = table_of(table)
        for name, spec in table_fields(table).items():
            meta = spec.metadata
            lines.append(
                f"  {name:<20} default {values.get(name)!r:<12} {accepted_words(meta)}: "
                f"{meta['doc']}"
            )
    return "\n".join(lines)

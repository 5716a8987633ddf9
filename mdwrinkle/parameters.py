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
import numbers
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar, Mapping

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from mdwrinkle.errors import ParameterError
from mdwrinkle.protocol import STEPPERS
from mdwrinkle.text_files import decode_utf8

#: Accepted values of ``model.bending``: the literal reading of the paper
#: (normal to the line joining a particle's two neighbours, a 4-body term) and
#: the bond-normal variant (3-body).
BENDING_DEFINITIONS = ("neighbor", "bond")

#: Accepted values of ``noise.symmetry_breaking`` (see mdwrinkle.run).
SYMMETRY_BREAKING = ("auto", "kick", "initial")

#: Accepted values of ``protocol.line_search`` (paper_cg: Numerical Recipes' line minimizers).
LINE_SEARCHES = ("linmin", "dlinmin")

#: Accepted values of ``events.detector`` (mdwrinkle.events).
DETECTORS = ("amplitude", "prominence")

#: Accepted values of ``protocol.line_energy`` (paper_cg: how linmin's f1dim is evaluated).
LINE_ENERGIES = ("closed_form", "engine")

#: Accepted values of ``protocol.at_itmax`` (paper_cg: a step that reaches ``itmax``).
AT_ITMAX = ("continue", "stop")

#: Accepted values of ``protocol.kind``: how the rings follow the shrink
#: (one stepper module each, registered in :data:`mdwrinkle.protocol.STEPPERS`).
PROTOCOL_KINDS = tuple(STEPPERS)

#: Accepted values of ``protocol.engine`` (mdwrinkle.engine): one OpenMM context
#: per run, or the NumPy reference that validates it.
ENGINES = ("openmm", "reference")

#: ``protocol.delta`` of a system that leaves it at 0, by ``protocol.kind``.  The
#: shrink step of the minimizing protocols is the paper's; finite rate only looks
#: every delta (its time step is apart): 5e-4 resolves the events to 5e-4 of
#: strain while the looks (events, rows) cost 8 % of the stepping at N = 200
#: (analysis/BENCHMARK.md, ``benchmark.py --goals``).
DEFAULT_DELTA = {"quasistatic": 1e-5, "paper_cg": 1e-5, "finite_rate": 5e-4}

#: Accepted values of ``protocol.scheme`` (time stepping of ``finite_rate``).
SCHEMES = ("auto", "explicit", "implicit")


# --------------------------------------------------------------------------- checks
def _finite(value: float) -> bool:
    return math.isfinite(value)


def _check(kind: type, accepted: str, predicate=lambda v: True, choices=None):
    """Field metadata: the Python type, a human-readable range and its test."""
    return {"kind": kind, "accepted": accepted, "predicate": predicate, "choices": choices}


POSITIVE = _check(float, "a finite number > 0", lambda v: _finite(v) and v > 0)
NON_NEGATIVE = _check(float, "a finite number >= 0", lambda v: _finite(v) and v >= 0)
UNIT_OPEN = _check(float, "a finite number with 0 < value < 1", lambda v: _finite(v) and 0 < v < 1)

#: Largest length (R0, a3) and model constant (V1, V2, V3, J) accepted: the
#: energy of Eq. (sim), V (length)^2 N, and the float32 Angstrom of the DCD stay
#: far from overflow (R0 = 1e308 would make every position infinite).
MAX_MODEL_VALUE = 1e8
LENGTH = _check(float, f"a finite number > 0 and <= {MAX_MODEL_VALUE:g}",
                lambda v: _finite(v) and 0 < v <= MAX_MODEL_VALUE)
CONSTANT = _check(float, f"a finite number > 0 and <= {MAX_MODEL_VALUE:g}",
                  lambda v: _finite(v) and 0 < v <= MAX_MODEL_VALUE)
CONSTANT_OR_ZERO = _check(float, f"a finite number >= 0 and <= {MAX_MODEL_VALUE:g}",
                          lambda v: _finite(v) and 0 <= v <= MAX_MODEL_VALUE)

#: Largest C ``int`` (OpenMM's random seed and iteration counts are 32-bit).
INT32_MAX = 2**31 - 1

#: Most steps a run may take (a signed 64-bit count: the ``step`` columns).
MAX_STEPS = 2**63 - 1


def _param(default, check, doc):
    return field(default=default, metadata={**check, "doc": doc})


class _CheckedOnBuild:
    """Validation at the source: every field is checked against its metadata
    (:func:`_coerce`) when the dataclass is built, from a system file or
    directly in Python (``ModelParameters(N=3)`` raises like ``model.N = 3``
    in a file), and stored typed (an int given for a float becomes a float)."""

    #: The table of a system file this dataclass is (the ``section`` of ``section.key``).
    section: ClassVar[str]

    def __post_init__(self):
        for spec in dataclasses.fields(self):
            object.__setattr__(self, spec.name, _coerce(self.section, spec, getattr(self, spec.name)))


# ------------------------------------------------------------------ the extra terms
def _sub_table(cls: type, optional: bool):
    """Builder of a sub-table's dataclass ``cls`` from a mapping (or an instance; ``None``
    for an optional term that is off), validating every key, for :func:`_coerce`."""

    def build(name: str, value: Any):
        if isinstance(value, cls) or (optional and value is None):
            return value
        if not isinstance(value, Mapping):
            raise ParameterError(f"{name}: expected a table, got {type(value).__name__} {value!r}")
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(value) - fields)
        if unknown:
            raise ParameterError(f"{name}.{unknown[0]}: unknown key; accepted keys: "
                                 f"{', '.join(sorted(fields))}")
        return cls(**value)

    return build


def _term(cls: type, doc: str):
    """An optional sub-table of ``[model.extra]`` (absent: the term is off)."""
    return field(default=None, metadata={"table": _sub_table(cls, optional=True), "doc": doc,
                                         "accepted": f"a table of {', '.join(f.name for f in dataclasses.fields(cls))}"})


@dataclass(frozen=True)
class ExcludedVolumeParameters(_CheckedOnBuild):
    """``[model.extra.excluded_volume]``: WCA repulsion between each particle of one chain
    and the segments of the other chain near it (mdwrinkle.extra_terms.ExcludedVolume)."""

    section: ClassVar[str] = "model.extra.excluded_volume"

    epsilon: float = _param(1.0, CONSTANT, "strength of the WCA repulsion 4 eps [(sigma/d)^12 - "
                            "(sigma/d)^6] + eps, d the particle-segment distance")
    sigma: float = _param(0.15, LENGTH, "range: the repulsion acts for d < 2^(1/6) sigma (keep "
                          "below a3 so that the circle does not feel it)")
    window: int = _param(3, _check(int, "an integer >= 1", lambda v: v >= 1),
                         "particle i meets the segments (j, j+1) of the other chain with |j - i| <= window")


@dataclass(frozen=True)
class QuarticRungParameters(_CheckedOnBuild):
    """``[model.extra.quartic_rungs]``: a stiffening rung ``V4 (r - a3)^4`` on top of V3
    (mdwrinkle.extra_terms.QuarticRungs)."""

    section: ClassVar[str] = "model.extra.quartic_rungs"

    V4: float = _param(10.0, CONSTANT, "quartic rung constant: V4 (|r_1i - r_2i| - a3)^4 added to "
                       "each rung")


@dataclass(frozen=True)
class ExtraTerms(_CheckedOnBuild):
    """``[model.extra]``: terms added to Eq. (sim), one sub-table each (absent = off)."""

    section: ClassVar[str] = "model.extra"

    excluded_volume: ExcludedVolumeParameters | None = _term(
        ExcludedVolumeParameters, "excluded volume between the chains: they cannot cross")
    quartic_rungs: QuarticRungParameters | None = _term(
        QuarticRungParameters, "nonlinear (stiffening) rungs")

    @property
    def names(self) -> tuple[str, ...]:
        """The terms switched on."""
        return tuple(f.name for f in dataclasses.fields(self) if getattr(self, f.name) is not None)


# ------------------------------------------------------------------ the dataclasses
@dataclass(frozen=True)
class ModelParameters(_CheckedOnBuild):
    """The two-ring model of Eq. (sim).

    Chain 1 is the outer chain (the stiff strip, carrying the bending term J and
    the springs V1), chain 2 the inner chain (the shrinking membrane, springs
    V2); the N rungs i-i carry V3.  ``V1`` and ``V2`` follow the equation's
    pairing (V_j with chain j); the paper's text pairs them the other way round
    ("V1 and V2 ... of the inner and outer chains, respectively"), which a
    system file obtains by swapping the two numbers.
    """

    section: ClassVar[str] = "model"

    N: int = _param(200, _check(int, "an integer >= 4", lambda v: v >= 4), "particles per chain")
    R0: float = _param(15.0, LENGTH, "radius of the inner ring at the stress-free start")
    a3: float = _param(0.3, LENGTH, "rest length of the rungs (membrane thickness)")
    J: float = _param(0.5, CONSTANT_OR_ZERO, "bending constant of the outer chain")
    V1: float = _param(50.0, CONSTANT, "spring constant of the outer chain (chain 1)")
    V2: float = _param(2.0, CONSTANT, "spring constant of the inner chain (chain 2)")
    V3: float = _param(30.0, CONSTANT, "spring constant of the rungs")
    bending: str = _param(
        "neighbor",
        _check(str, "one of 'neighbor', 'bond'", choices=BENDING_DEFINITIONS),
        "normal of particle i: 'neighbor' = normal to r_{i+1} - r_{i-1} (4-body, the "
        "paper's wording); 'bond' = normal of bond i (3-body)",
    )
    extra: ExtraTerms = field(default_factory=ExtraTerms, metadata={
        "table": _sub_table(ExtraTerms, optional=False),
        "accepted": "a table of sub-tables excluded_volume, quartic_rungs",
        "doc": "terms added to Eq. (sim) as OpenMM forces (mdwrinkle.extra_terms)"})

    def __post_init__(self):
        super().__post_init__()
        volume = self.extra.excluded_volume
        if volume is not None and volume.window > (self.N - 2) // 2:
            raise ParameterError(
                f"model.extra.excluded_volume.window: got {volume.window} with N = {self.N}; "
                f"accepted: 1 <= window <= (N - 2) // 2 = {(self.N - 2) // 2}")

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


@dataclass(frozen=True)
class ProtocolParameters(_CheckedOnBuild):
    """How a2 shrinks and how the rings follow it.

    The run advances in steps of ``delta`` of strain; after each step it
    looks for events and records what its reporters ask for.  What happens
    within a step is the protocol ``kind``: ``"quasistatic"`` (shrink, then
    minimize with OpenMM's L-BFGS), ``"finite_rate"`` (overdamped relaxation
    dynamics while a2 shrinks at ``rate``), ``"paper_cg"`` (shrink, then the
    paper's conjugate gradients with Numerical Recipes' stopping rule ``ftol``).
    """

    section: ClassVar[str] = "protocol"

    kind: str = _param(
        "quasistatic",
        _check(str, "one of " + ", ".join(repr(k) for k in PROTOCOL_KINDS), choices=PROTOCOL_KINDS),
        "'quasistatic': minimize after each shrink step; 'finite_rate': overdamped dynamics "
        "x <- x + dt F + sqrt(2 kT dt) xi while s = rate t; 'paper_cg': the paper's conjugate "
        "gradients after each shrink step, stopped by ftol",
    )
    delta: float = _param(
        0.0, _check(float, "a finite number with 0 <= value < 1 (0: the protocol's default)",
                    lambda v: _finite(v) and 0 <= v < 1),
        "strain per step of the run (quasistatic, paper_cg: the shrink step of a2 relative to "
        "a2_0; finite_rate: the strain between two looks at the rings, independent of dt); "
        "0 = the protocol's default: 1e-5 (quasistatic, paper_cg), 5e-4 (finite_rate)",
    )
    rate: float = _param(
        2e-4, POSITIVE, "finite_rate: strain per unit time (time in units of the mobility, 1)"
    )
    dt: float = _param(
        0.0, NON_NEGATIVE,
        "finite_rate: time step; 0 = automatic (stable for explicit Euler: 1 / lambda_max of "
        "the Hessian at the start)",
    )
    scheme: str = _param(
        "auto",
        _check(str, "one of 'auto', 'explicit', 'implicit'", choices=SCHEMES),
        "finite_rate: 'explicit' Euler inside an OpenMM CustomIntegrator (dt < 2/lambda_max); "
        "'implicit': linearly implicit Euler (NumPy/SciPy), dt set by the wrinkles' growth "
        "rates; 'auto': the fastest at equal events, measured: implicit (analysis/BENCHMARK.md)",
    )
    ftol: float = _param(
        1e-10, POSITIVE,
        "paper_cg: Numerical Recipes' frprmn stopping rule 2|F_new - F_old| <= ftol (|F_new| + "
        "|F_old| + 1e-10) on the energy F of Eq. (sim)",
    )
    line_search: str = _param(
        "linmin",
        _check(str, "one of 'linmin', 'dlinmin'", choices=LINE_SEARCHES),
        "paper_cg: Numerical Recipes' line minimizer, 'linmin' (mnbrak + brent, energies only; "
        "the one the book's frprmn calls) or 'dlinmin' (mnbrak + dbrent, with derivatives)",
    )
    line_energy: str = _param(
        "closed_form",
        _check(str, "one of 'closed_form', 'engine'", choices=LINE_ENERGIES),
        "paper_cg: the energy along a line minimization, F(p + alpha xi): 'closed_form' "
        "(quadratics in alpha set up once per line, mdwrinkle.ring_line; same values to "
        "round-off, 10x cheaper) or 'engine' (the book's f1dim: one engine call per point)",
    )
    itmax: int = _param(
        200, _check(int, "an integer >= 1", lambda v: v >= 1),
        "paper_cg: CG iterations allowed per shrink step (the book's frprmn ITMAX = 200)",
    )
    at_itmax: str = _param(
        "continue",
        _check(str, "one of 'continue', 'stop'", choices=AT_ITMAX),
        "paper_cg: a step that reaches itmax: 'continue' (the next shrink step starts where "
        "the CG stopped) or 'stop' (the run fails there, as the book's nrerror)",
    )
    max_strain: float = _param(0.2, UNIT_OPEN, "stop at this strain s = 1 - a2/a2_0")
    tolerance: float = _param(
        0.0,
        NON_NEGATIVE,
        "RMS residual force at which a step's minimization stops; 0 = automatic "
        "(tolerance_factor times the force a paper-sized step, delta = 1e-5, applies)",
    )
    tolerance_factor: float = _param(
        5e-3, POSITIVE, "automatic tolerance, as a fraction of 2 V2 a2_0 1e-5"
    )
    max_residual_factor: float = _param(
        10.0,
        POSITIVE,
        "a step fails when its maximum residual force exceeds this many tolerances",
    )
    minimizer: str = _param(
        "newton",
        _check(str, "one of 'lbfgs', 'newton'", choices=("lbfgs", "newton")),
        "quasistatic: 'lbfgs' (OpenMM's LocalEnergyMinimizer) or 'newton' (damped Newton with "
        "the analytic banded Hessian, L-BFGS as fallback; 2.5-4x LAMMPS CG over whole runs, "
        "analysis/BENCHMARK.md)",
    )
    max_iterations: int = _param(
        0, _check(int, f"an integer >= 0 and <= {INT32_MAX} (OpenMM's limit)",
                  lambda v: 0 <= v <= INT32_MAX),
        "minimizer iterations per call; 0 = until converged",
    )
    report_every: int = _param(
        100, _check(int, "an integer >= 1", lambda v: v >= 1),
        "record observables every this many steps",
    )
    trajectory_every: int = _param(
        1000, _check(int, "an integer >= 1", lambda v: v >= 1),
        "write a DCD frame every this many steps",
    )
    checkpoint_every: int = _param(
        2000, _check(int, "an integer >= 1", lambda v: v >= 1),
        "write a checkpoint every this many steps",
    )
    platform: str = _param(
        "Reference", _check(str, "the name of an installed OpenMM platform"),
        "OpenMM platform (Reference by default: on 2 shared cores CPU was not consistently "
        "faster for any protocol at N = 200 .. 2e4, with the same events; "
        "analysis/platforms.py, analysis/BENCHMARK.md; CUDA or OpenCL for a GPU)",
    )
    engine: str = _param(
        "openmm",
        _check(str, "one of 'openmm', 'reference'", choices=ENGINES),
        "where every protocol takes its energies and forces: 'openmm' (one OpenMM context on "
        "protocol.platform) or 'reference' (the NumPy reference of Eq. sim, its validator)",
    )
    stop_at_breakdown: bool = _param(
        True, _check(bool, "true or false"), "stop when the inner chain crosses the outer chain"
    )

    def __post_init__(self):
        super().__post_init__()
        if self.delta == 0:  # the protocol's default (frozen: set once, here)
            object.__setattr__(self, "delta", DEFAULT_DELTA.get(self.kind, DEFAULT_DELTA["quasistatic"]))


@dataclass(frozen=True)
class NoiseParameters(_CheckedOnBuild):
    """Seeded in-plane perturbation that breaks the circular symmetry."""

    section: ClassVar[str] = "noise"

    amplitude: float = _param(1e-6, NON_NEGATIVE, "RMS in-plane displacement of each particle")
    temperature: float = _param(
        1.6667e-16, NON_NEGATIVE,
        "finite_rate: kT of the overdamped Langevin noise sqrt(2 kT dt) per coordinate per step "
        "(the default is RMS 1e-9 per step at dt = 0.003: round-off, independent of dt)",
    )
    seed: int = _param(
        0, _check(int, f"an integer >= 0 and <= {INT32_MAX - 1} (OpenMM's seed is a 32-bit "
                       "int, and it gets seed + 1)", lambda v: 0 <= v <= INT32_MAX - 1),
        "random seed")
    kick_amplitude: float = _param(
        3e-4, NON_NEGATIVE,
        "RMS displacement per particle of each symmetry-breaking kick (symmetry_breaking = 'kick')",
    )
    kick_interval: float = _param(
        1e-3, POSITIVE, "strain between two kicks (at least one step)"
    )
    symmetry_breaking: str = _param(
        "auto",
        _check(str, "one of 'auto', 'kick', 'initial'", choices=SYMMETRY_BREAKING),
        "'kick': add a seeded random kick (kick_amplitude) every kick_interval "
        "of strain, so the run leaves an unstable branch promptly; 'initial': noise only "
        "at the start (the paper's round-off); 'auto': the protocol's own choice (quasistatic: "
        "'kick'; paper_cg: 'initial', as the paper)",
    )


@dataclass(frozen=True)
class EventParameters(_CheckedOnBuild):
    """Thresholds of the event detectors (mdwrinkle.events)."""

    section: ClassVar[str] = "events"

    onset_fraction: float = _param(
        0.01, POSITIVE,
        "first generation: the dominant shape mode's amplitude exceeds this fraction of a3",
    )
    mode_gap: float = _param(
        0.2, UNIT_OPEN,
        "second generation: a peak at n <= (1 - mode_gap) n1 (n1: the first generation's band)",
    )
    band_floor: float = _param(
        0.1, UNIT_OPEN,
        "the first generation's band: the modes around its peak, at its onset, whose amplitude "
        "is at least this fraction of the peak's; n1 of mode_gap is the band's lowest mode",
    )
    crossing_window: int = _param(
        3, _check(int, "an integer >= 1", lambda v: v >= 1),
        "chain crossing test compares segments whose indices differ by at most this",
    )
    detector: str = _param(
        "amplitude",
        _check(str, "one of 'amplitude', 'prominence'", choices=DETECTORS),
        "onsets: 'amplitude' (the dominant mode's amplitude above onset_fraction a3) or "
        "'prominence' (the paper's 'sudden appearance of pronounced peaks': the dominant mode's "
        "power over the median shape-mode power above prominence, and risen by rise_factor in "
        "each of the last rise_reports intervals of rise_interval strain)",
    )
    prominence: float = _param(
        1e3, POSITIVE,
        "detector 'prominence': the dominant shape mode's power over the median power of the "
        "shape modes (n >= 2) must exceed this",
    )
    rise_factor: float = _param(
        3.0, _check(float, "a finite number > 1", lambda v: _finite(v) and v > 1),
        "detector 'prominence': the peak's power must have grown by at least this factor in "
        "each of the last rise_reports intervals",
    )
    rise_reports: int = _param(
        4, _check(int, "an integer >= 1", lambda v: v >= 1),
        "detector 'prominence': how many consecutive intervals of rise_interval the rise must last",
    )
    prominence_from: float = _param(
        0.01, NON_NEGATIVE,
        "detector 'prominence': looks for onsets from this strain on (paper_cg's relaxation of "
        "the initial noise sweeps growing, prominent peaks through the spectrum in the first "
        "0.005 .. 0.01 of strain)",
    )
    rise_interval: float = _param(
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
        return {name: plain_table(dataclasses.asdict(getattr(self, name))) for name in SECTIONS}

    def replace(self, **changes: Mapping[str, Any]) -> "SystemParameters":
        """A copy with some keys changed, e.g. ``replace(model={"J": 1.0})``; validated."""
        merged = self.to_dict()
        for section, values in changes.items():
            if section not in SECTIONS:
                raise ParameterError(f"{section}: unknown table; accepted: {', '.join(SECTIONS)}")
            merged[section].update(values)
        return system_from_dict(merged)


def plain_table(table: dict[str, Any]) -> dict[str, Any]:
    """``table`` without the keys whose value is None (the extra terms that are off), so
    that it reads back as a system file (TOML has no null)."""
    return {key: plain_table(value) if isinstance(value, dict) else value
            for key, value in table.items() if value is not None}


SECTIONS: dict[str, type] = {
    "model": ModelParameters,
    "protocol": ProtocolParameters,
    "noise": NoiseParameters,
    "events": EventParameters,
}


# ------------------------------------------------------------------ building them
def _coerce(section: str, spec: dataclasses.Field, value: Any) -> Any:
    """Check one value against its field's metadata and return it typed."""
    meta = spec.metadata
    name = f"{section}.{spec.name}"
    if "table" in meta:  # a sub-table (model.extra and its terms): its own dataclass
        return meta["table"](name, value)
    kind = meta["kind"]
    accepted = meta["accepted"]
    # NumPy numbers (from a sweep grid, a script) as plain ones (NumPy's bool is
    # neither Integral nor Real; this module imports no NumPy: see tests/test_packaging.py)
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        value = int(value)
    elif isinstance(value, numbers.Real) and not isinstance(value, bool):
        value = float(value)
    if kind is float:
        ok_type = isinstance(value, (int, float)) and not isinstance(value, bool)
        value = float(value) if ok_type else value
    elif kind is int:
        ok_type = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok_type = isinstance(value, kind)
    if not ok_type:
        raise ParameterError(
            f"{name}: expected {kind.__name__}, got {type(value).__name__} {value!r}; "
            f"accepted: {accepted}"
        )
    choices = meta["choices"]
    if choices is not None and value not in choices:
        raise ParameterError(f"{name}: got {value!r}; accepted: {accepted}")
    if not meta["predicate"](value):
        raise ParameterError(f"{name}: got {value!r}; accepted: {accepted}")
    return value


def section_from_dict(section: str, values: Mapping[str, Any]):
    """Build one table's dataclass from a mapping, validating every key."""
    cls = SECTIONS[section]
    if not isinstance(values, Mapping):
        raise ParameterError(f"{section}: expected a table, got {type(values).__name__}")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(values) - set(fields))
    if unknown:
        raise ParameterError(
            f"{section}.{unknown[0]}: unknown key; accepted keys: {', '.join(fields)}"
        )
    return cls(**{k: _coerce(section, fields[k], v) for k, v in values.items()})


def system_from_dict(data: Mapping[str, Any]) -> SystemParameters:
    """Build and validate a :class:`SystemParameters` from nested mappings."""
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise ParameterError(f"{unknown[0]}: unknown table; accepted: {', '.join(SECTIONS)}")
    return SystemParameters(
        **{name: section_from_dict(name, data.get(name, {})) for name in SECTIONS}
    )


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
            return tomllib.loads(decode_utf8(handle.read(), path, "a system file (TOML)"))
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
SYSTEMS_DIR = Path(__file__).resolve().parent.parent / "systems"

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


# ------------------------------------------------------------------ the size limit
#: Environment variable holding the memory limit in GiB (default
#: :data:`DEFAULT_MEMORY_LIMIT_GIB`); a system whose estimate
#: (:func:`estimated_memory_bytes`) exceeds it is refused at validation.
MEMORY_LIMIT_VARIABLE = "MDWRINKLE_MAX_MEMORY_GIB"

#: The memory limit without :data:`MEMORY_LIMIT_VARIABLE`, in GiB.
DEFAULT_MEMORY_LIMIT_GIB = 4.0

#: Peak resident memory of one run, measured (peak RSS of one relaxation step
#: with OpenMM's CPU platform, and of a linear-stability scan, at N = 1e5 ..
#: 1e6; analysis of issue 11): the Python process with its libraries ...
MEMORY_BASE_BYTES = 250 * 2**20
#: ... plus, per ring site (per unit of N), the OpenMM context, the L-BFGS
#: history and the step's position copies (1150 B measured) ...
MEMORY_RELAX_BYTES_PER_N = 1300
#: ... plus the linear-stability scan (the 4x4 mode Hessians, 400 B measured) ...
MEMORY_STABILITY_BYTES_PER_N = 500
#: ... plus the spectra the run keeps (per recorded row, the power of N/2 + 1
#: modes of each of the two chains, float64, held twice when a checkpoint
#: stacks them) ...
MEMORY_SPECTRA_BYTES_PER_N_ROW = 2 * 8
#: ... and the trajectory frames it keeps (2N x 2 float32, stacked into 2N x 3
#: Angstrom when written).
MEMORY_FRAME_BYTES_PER_N = 2 * (8 + 12)


def memory_limit_bytes() -> float:
    """The memory limit (bytes): ``MDWRINKLE_MAX_MEMORY_GIB`` GiB, default 4 GiB."""
    text = os.environ.get(MEMORY_LIMIT_VARIABLE)
    if text is None or not text.strip():
        return DEFAULT_MEMORY_LIMIT_GIB * 2**30
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(
            f"{MEMORY_LIMIT_VARIABLE}: got {text!r}; accepted: a number of GiB > 0"
        )
    return value * 2**30


def _per_n_bytes(system: SystemParameters) -> float:
    """Bytes per unit of N of a run of ``system`` (see the MEMORY_* constants)."""
    p = system.protocol
    steps = math.ceil(p.max_strain / p.delta)
    rows = steps // p.report_every + 8  # + event rows
    frames = steps // p.trajectory_every + 8  # + start and event frames
    return (MEMORY_RELAX_BYTES_PER_N + MEMORY_STABILITY_BYTES_PER_N
            + MEMORY_SPECTRA_BYTES_PER_N_ROW * rows + MEMORY_FRAME_BYTES_PER_N * frames)


def estimated_memory_bytes(system: SystemParameters) -> float:
    """Peak memory (bytes) that a run of ``system`` is estimated to need.

    Linear in ``model.N``: :data:`MEMORY_BASE_BYTES` plus, per unit of N, the
    OpenMM relaxation, the linear-stability scan, and the spectra rows and
    trajectory frames the run holds (their numbers follow from ``max_strain /
    delta``, ``report_every`` and ``trajectory_every``).  An estimate from
    measured peaks, meant to refuse what cannot fit, not to budget exactly.
    """
    return MEMORY_BASE_BYTES + system.model.N * _per_n_bytes(system)


def check_memory(system: SystemParameters) -> None:
    """Refuse a system whose estimated memory exceeds the limit (one line, naming model.N).

    Raises
    ------
    ParameterError
        If :func:`estimated_memory_bytes` exceeds :func:`memory_limit_bytes`.
    """
    limit = memory_limit_bytes()
    need = estimated_memory_bytes(system)
    if need <= limit:
        return
    largest = max(0, int((limit - MEMORY_BASE_BYTES) / _per_n_bytes(system)))
    raise ParameterError(
        f"model.N: got {system.model.N}, which needs about {need / 2**30:.3g} GiB, above the "
        f"limit of {limit / 2**30:.3g} GiB; accepted: N <= {largest} with this protocol, or "
        f"raise the limit with {MEMORY_LIMIT_VARIABLE}=<GiB>"
    )


def describe_parameters() -> str:
    """A plain-text table of every key, the value a system file gets when it leaves the key
    out (the packaged default system's), accepted values and meaning."""
    defaults = default_system()
    lines = []
    for section, cls in SECTIONS.items():
        lines.append(f"[{section}]")
        for f in dataclasses.fields(cls):
            value = getattr(getattr(defaults, section), f.name)
            lines.append(
                f"  {f.name:<20} default {value!r:<12} {f.metadata['accepted']}: "
                f"{f.metadata['doc']}"
            )
    return "\n".join(lines)

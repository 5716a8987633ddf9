"""The term contract of [model.extra] (mdwrinkle.model.terms): the registry builds the
system file's sub-tables, every term's line energy is the engine's energy on the line, the
linear stability includes the terms, and a term defined here, in the test, gets every
face of the package (forces, Hessian, line energy, stability, each protocol on both engines)
from the contract alone."""

import dataclasses
import sys
from pathlib import Path
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pytest
import scipy.linalg

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from mdwrinkle.config.fields import CONSTANT, CheckedOnBuild, param
from mdwrinkle.config.overrides import system_toml
from mdwrinkle.config.schema import ModelParameters, describe_parameters, system_from_dict
from mdwrinkle.errors import ParameterError
from mdwrinkle.model import reference
from mdwrinkle.model.engine import OpenMMEngine, ReferenceEngine
from mdwrinkle.model.geometry import initial_positions, ring, seeded_noise
from mdwrinkle.model.hessian import RingHessian, spring_blocks
from mdwrinkle.model.line_energy import RingLine
from mdwrinkle.model.openmm_system import OpenMMRings
from mdwrinkle.model.terms import registry
from mdwrinkle.model.terms.parameters import ExcludedVolumeParameters, QuarticRungParameters
from mdwrinkle.model.terms.term import Term
from mdwrinkle.protocols import make_stepper
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.theory import stability
from helpers.parity import finite_difference_deviation, finite_difference_hessian
from helpers.tolerances import (CLOSED_FORM_ENERGY_FTOLS, ENERGY_RTOL, EV_LINE_RTOL, EVENT_STRAIN_ATOL, EXTRA_FD_RTOL,
                        EXTRA_HESSIAN_RTOL, FORCE_RTOL, LINE_ENERGY_RTOL)


# ------------------------------------------------------------------ a term of the test's own
@dataclass(frozen=True)
class DiagonalRungParameters(CheckedOnBuild):
    """``[model.extra.diagonal_rungs]``: harmonic rungs from outer particle i to inner i +- 1."""

    section: ClassVar[str] = "model.extra.diagonal_rungs"

    V5: float = param(0.2, CONSTANT, "diagonal rung constant: V5 (|r_1i - r_2,i+-1| - b)^2")


class DiagonalRungs(Term):
    """``V5 (|r_{1,i} - r_{2,i+-1}| - b)^2``, ``b`` their length on the stress-free start:
    crossed braces between the chains (symmetric under the mirror through a rung), a shear
    stiffness that moves the circle and its stability."""

    name = "diagonal_rungs"
    parameters_class = DiagonalRungParameters

    def __init__(self, model, parameters):
        super().__init__(model, parameters)
        self.V5 = parameters.V5
        start = initial_positions(model)
        self.rest = float(np.linalg.norm(start[0] - start[model.N + 1]))

    def make_particles(self):
        n, cells = self.model.N, np.arange(self.model.N)
        return np.vstack((np.column_stack((cells, n + (cells + 1) % n)),
                          np.column_stack((cells, n + (cells - 1) % n))))

    def openmm_force(self):
        import openmm

        force = openmm.CustomBondForce(f"{self.V5!r}*(r - {self.rest!r})^2")
        for i, j in self.particles:
            force.addBond(int(i), int(j), [])
        return force

    def local_energy_and_gradient(self, p):
        d = p[:, 0] - p[:, 1]
        r = np.linalg.norm(d, axis=1)
        g = (2.0 * self.V5 * (r - self.rest) / r)[:, None] * d
        return self.V5 * (r - self.rest) ** 2, np.stack((g, -g), axis=1)

    def hessian_blocks(self, p):
        k = spring_blocks(p[:, 0] - p[:, 1], self.V5, self.rest)
        return np.block([[k, -k], [-k, k]])

    def line_energy(self, p, xi):
        d, w = p[self.particles[:, 0]] - p[self.particles[:, 1]], xi[self.particles[:, 0]] - xi[self.particles[:, 1]]
        c0, c1, c2 = (np.einsum("ij,ij->i", d, d), 2.0 * np.einsum("ij,ij->i", d, w),
                      np.einsum("ij,ij->i", w, w))

        def f1dim(alpha):
            s = np.sqrt(c0 + alpha * (c1 + alpha * c2)) - self.rest
            return self.V5 * float(np.dot(s, s))

        return f1dim


@dataclass(frozen=True)
class LineLessParameters(DiagonalRungParameters):
    section: ClassVar[str] = "model.extra.line_less_rungs"


class LineLessRungs(DiagonalRungs):
    """The same term without a line energy (the base class's None)."""

    name = "line_less_rungs"
    parameters_class = LineLessParameters
    line_energy = Term.line_energy


@pytest.fixture
def diagonal_rungs():
    registry.register(DiagonalRungs)
    yield
    registry.unregister("diagonal_rungs")


#: A small finite-mode reading (tests/test_engine_events.py's): s_c = 0.065 without terms.
SMALL = {"N": 48, "R0": 4.0, "a3": 0.3, "J": 0.005, "V1": 50.0, "V2": 2.0, "V3": 1.0, "bending": "bond"}
TOY = {"diagonal_rungs": {"V5": 0.05}}


def small_model(extra=None, **changes) -> ModelParameters:
    return system_from_dict({"model": {**SMALL, **changes, "extra": extra or {}}}).model


def crowded(model, seed=5, gap=0.55):
    """The rings perturbed, the inner chain pushed towards the outer one (a gap of
    ``gap a3``): particle-segment distances inside the excluded volume's range."""
    rng = np.random.default_rng(seed)
    x = initial_positions(model) + rng.normal(scale=0.04, size=(2 * model.N, 2))
    x[model.N:] *= (model.R0 + gap * model.a3) / model.R0
    return x


# ------------------------------------------------------------------ the registry
def test_the_extra_table_is_the_registry(diagonal_rungs):
    system = system_from_dict({"model": {"N": 20, "R0": 3.0, "extra": {"diagonal_rungs": {"V5": 0.3},
                                                                       "quartic_rungs": {}}}})
    assert system.model.extra.names == ("quartic_rungs", "diagonal_rungs")  # registry order
    assert system.model.extra.diagonal_rungs == DiagonalRungParameters(V5=0.3)
    assert system.model.extra.excluded_volume is None
    assert system_from_dict(system.to_dict()) == system
    text = system_toml(system)
    assert "extra = { quartic_rungs = { V4 = 10.0 }, diagonal_rungs = { V5 = 0.3 } }" in text
    assert system_from_dict(tomllib.loads(text)) == system
    assert "excluded_volume, quartic_rungs, diagonal_rungs" in describe_parameters()
    with pytest.raises(ParameterError, match=r"model.extra.diagonal_rungs.V5: got -1.0; accepted: a finite"):
        system.replace(model={"extra": {"diagonal_rungs": {"V5": -1}}})
    with pytest.raises(ParameterError, match=r"model.extra.bad: unknown key; accepted keys: "
                                             r"excluded_volume, quartic_rungs, diagonal_rungs"):
        system_from_dict({"model": {"extra": {"bad": {}}}})


def test_an_unregistered_term_is_refused_naming_the_accepted_ones():
    with pytest.raises(ParameterError, match=r"model.extra.diagonal_rungs: unknown key; accepted keys: "
                                             r"excluded_volume, quartic_rungs$"):
        system_from_dict({"model": {"extra": {"diagonal_rungs": {}}}})
    with pytest.raises(ValueError, match="registered already"):
        registry.register(registry.term_class("quartic_rungs"))


def test_the_registry_loads_no_term_arithmetic_until_asked():
    """The parameters come from light modules; a term's class is imported on first use."""
    import subprocess

    code = ("import sys; from mdwrinkle.config.schema import system_from_dict; "
            "system_from_dict({'model': {'extra': {'quartic_rungs': {}, 'excluded_volume': {}}}}); "
            "print(sorted(m for m in sys.modules if m.startswith('mdwrinkle.model.terms')), 'numpy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["['mdwrinkle.model.terms',", "'mdwrinkle.model.terms.parameters',",
                           "'mdwrinkle.model.terms.registry']", "False"]


# ------------------------------------------------------------------ the line energy of each term
PACKAGED = {"excluded_volume": {"excluded_volume": dataclasses.asdict(ExcludedVolumeParameters(epsilon=0.7, sigma=0.2, window=2))},
            "quartic_rungs": {"quartic_rungs": dataclasses.asdict(QuarticRungParameters(V4=40.0))}}


def assert_line_energy_is_the_engines(model, x, a2, alphas):
    """RingLine's f1dim equals the reference and the OpenMM energy at x + alpha xi."""
    xi = -reference.forces(x, model, a2)
    f1 = RingLine(model, a2).along(x, xi)
    rings = OpenMMRings(model, x, a2=a2, platform="Reference")
    extra_seen = 0.0
    for alpha in alphas:
        terms = reference.energy_terms(x + alpha * xi, model, a2)
        scale = sum(abs(v) for v in terms.values()) + model.N
        rings.set_positions(x + alpha * xi)
        assert abs(f1(alpha) - sum(terms.values())) <= LINE_ENERGY_RTOL * scale
        assert abs(f1(alpha) - rings.energy()) <= LINE_ENERGY_RTOL * scale
        extra_seen = max(extra_seen, *(abs(terms[name]) for name in model.extra.names))
    assert extra_seen > 1e-3  # the terms take part along the line


@pytest.mark.parametrize("which", PACKAGED)
@pytest.mark.parametrize("bending", ("bond", "neighbor"))
def test_each_terms_line_energy_is_the_engines_along_the_line(which, bending):
    model = ModelParameters(N=13, R0=3.0, a3=0.4, J=1.7, V1=50.0, V2=2.5, V3=31.0, bending=bending,
                            extra=PACKAGED[which])
    x, a2 = crowded(model, gap=0.55 * 0.4 / 0.4), model.a2_at(0.03)
    # the excluded volume's compound terms come into and out of reach along the line
    assert_line_energy_is_the_engines(model, x, a2, (0.0, 1e-4, 2e-3, 1e-2, -5e-3, 0.03))


def test_excluded_volume_line_energy_evaluates_only_what_is_within_reach():
    """Near alpha = 0 only the compound terms of the neighbour list are evaluated, more as
    |alpha| grows past the list's room (the bound on the distance loosens), and the energy
    is the term's own."""
    model = small_model({"excluded_volume": {"sigma": 0.25, "window": 2}})
    x = crowded(model, gap=0.15)
    term = registry.terms_of(model)[0]
    xi = -reference.forces(x, model, model.a2_at(0.02))
    f1, calls = term.line_energy(x, xi), []
    original = term.energy_on_line
    term.energy_on_line = lambda line, alpha: calls.append(line.vectors.shape[2]) or original(line, alpha)
    alphas = (0.0, 1e-3, -1e-2, 1.0)
    energies = [f1(alpha) for alpha in alphas]
    assert 0 < calls[0] < len(term.particles) / 2
    assert calls == sorted(calls) and calls[-1] == len(term.particles)
    term.energy_on_line = original
    for alpha, energy in zip(alphas, energies):
        assert energy == pytest.approx(term.energy(x + alpha * xi), rel=EV_LINE_RTOL, abs=0.0)


#: The excluded volume with its reach 2^(1/6) 0.27 = 0.303 just beyond a3 = 0.3: the
#: circle itself feels it at small strains.
TOUCHING = {"excluded_volume": {"epsilon": 0.3, "sigma": 0.27, "window": 2}}


def test_paper_cg_with_the_excluded_volume_is_the_same_with_either_line_energy():
    """The repulsion acts from the start (0.34 of the energy's scale) and all along; the
    closed-form line energy (the term's own energy on the compound terms in reach) follows
    the engine's f1dim step by step: the same energy to a few hundred ftol and the same
    positions to much less than the shrink's displacement (test_numerical_recipes.py's
    measures, for the same reason: round-off moves where the ftol rule stops)."""
    runs = []
    for kind in ("engine", "closed_form"):
        system = system_from_dict({"model": {**SMALL, "extra": TOUCHING},
                                   "protocol": {"kind": "paper_cg", "line_energy": kind, "delta": 1e-3,
                                                "ftol": 1e-10, "platform": "Reference"}})
        start = initial_positions(system.model) + seeded_noise(2 * system.model.N, 1e-3, 4)
        runs.append(make_stepper(system, start))
    assert runs[0].energy_terms()["excluded_volume"] > 0.1
    ftol = runs[0].ftol
    for k in range(1, 6):
        for stepper in runs:
            stepper.advance(k * 1e-3)
        a, b = runs
        assert a.energy_terms()["excluded_volume"] > 0.0
        energies = [s.engine.energy(s.positions, s.a2) for s in runs]
        assert abs(energies[0] - energies[1]) <= CLOSED_FORM_ENERGY_FTOLS * ftol * abs(energies[0])
        moved = np.max(np.abs(a.positions - start))
        assert np.max(np.abs(a.positions - b.positions)) <= 0.05 * moved
    assert moved > 1e-3


#: SMALL + [model.extra.excluded_volume] (defaults) in its collapse, the chains in contact:
#: paper_cg (closed form, reference engine, ftol 1e-10, itmax 200) from the settled noisy
#: circle (noise 1e-6, seed 0) at delta 2e-4, its state at step 450 (s = 0.09, amplitude
#: 0.17, every step there at itmax).
CONTACT_STATE = Path(__file__).parent / "data" / "paper_cg_contact_n48.npy"


def test_closed_form_is_the_engines_on_every_line_of_collapse_steps_in_contact():
    """20 shrink steps with the chains in contact, each stopped at itmax (as the collapse's
    steps are): along every line the engine's CG takes, the closed form (Eq. (sim) in
    closed form plus the excluded volume on the terms in reach, its neighbour list carried
    from line to line) gives the engine's energy at every point brent evaluates, while
    compound terms come into and out of contact.  (The two CGs' positions are not compared:
    in such a step a start moved by 1e-15 ends 1e-3 away under the engine's own f1dim,
    measured at this size, so only the functions can be the same.)"""
    from mdwrinkle.protocols.paper_cg.numerical_recipes import frprmn

    model = small_model({"excluded_volume": {}})
    term = registry.shared_terms_of(model)[0]
    engine = ReferenceEngine(model)
    x = np.load(CONTACT_STATE)
    assert engine.energy_terms(x, model.a2_at(0.09))["excluded_volume"] > 0.0
    worst, lines, touching = 0.0, 0, set()
    for k in range(1, 21):
        a2 = model.a2_at(0.09 + 2e-4 * k)
        ring = RingLine(model, a2)

        def func(y, a2=a2):
            return engine.energy(y, a2)

        def dfunc(y, a2=a2):
            return -engine.forces(y, a2)

        def line(p, xi, ring=ring, func=func):
            nonlocal lines
            closed, lines = ring.along(p, xi), lines + 1

            def f1dim(alpha):
                nonlocal worst
                y = p + alpha * xi
                energy = func(y)
                scale = sum(abs(v) for v in engine.energy_terms(y, a2).values()) + model.N
                worst = max(worst, abs(closed(alpha) - energy) / scale)
                touching.add(int(np.sum(term.local_energy_and_gradient(y[term.particles])[0] > 0)))
                return energy

            return f1dim, lambda alpha: float(np.vdot(dfunc(p + alpha * xi), xi))

        result = frprmn(x, func, dfunc, 1e-10, itmax=10, line=line)
        assert not result.converged  # a step at itmax
        x = result.p
        assert engine.energy_terms(x, a2)["excluded_volume"] > 0.0  # still in contact
    assert lines == 200
    assert worst <= LINE_ENERGY_RTOL
    assert len(touching) > 5 and max(touching) > 2  # contacts made and lost along the lines


def test_the_excluded_volumes_neighbour_list_gives_every_terms_energy_and_gradient():
    """The listed compound terms give the energy and gradient of all of them, through
    small moves (the list kept) and large ones (rebuilt)."""
    model = small_model({"excluded_volume": {"sigma": 0.2}})
    term = registry.terms_of(model)[0]
    rng = np.random.default_rng(3)
    x = crowded(model, gap=0.5)
    for scale in (1e-3, 1e-2, 0.05, 1e-3, 0.1):
        x = x + rng.normal(scale=scale, size=x.shape)
        energies, local = term.local_energy_and_gradient(x[term.particles])
        full = np.zeros_like(x)
        np.add.at(full, term.particles.ravel(), local.reshape(-1, 2))
        energy, gradient = term.energy_and_gradient(x)
        assert energy == pytest.approx(float(np.sum(energies)), rel=1e-13, abs=0.0) and energy > 0
        assert np.max(np.abs(gradient - full)) <= 1e-12 * np.max(np.abs(full))
        assert term.energy(x) == energy
        assert len(term.near_rows(x)) < len(term.particles)
    assert 1 < term.list_builds < 5


def test_closed_form_is_refused_before_any_work_for_a_term_without_line_energy(tmp_path):
    registry.register(LineLessRungs)
    try:
        system = system_from_dict({"model": {**SMALL, "extra": {"line_less_rungs": {}}},
                                   "protocol": {"kind": "paper_cg", "line_energy": "closed_form",
                                                "platform": "Reference"}})
        with pytest.raises(ParameterError, match=r"^protocol.line_energy: got 'closed_form', but the term "
                                                 r"model.extra.line_less_rungs provides no energy along a line; "
                                                 r"accepted: 'engine' with this term$"):
            run_shrink(system, tmp_path / "run")
        assert not (tmp_path / "run" / "observables.csv").exists()
        engine = system.replace(protocol={"line_energy": "engine", "max_strain": 0.002, "delta": 1e-3})
        assert run_shrink(engine, tmp_path / "engine")["status"] == "completed"
    finally:
        registry.unregister("line_less_rungs")


# ------------------------------------------------------------------ the stability with a term
#: The default system with quartic rungs of V4 = 1e4: s_c moves from 0.0892 (n_c = 33)
#: to 0.1063 (n_c = 36), 34 steps of delta = 5e-4.
QUARTIC_V4 = 1e4


def test_quartic_rungs_move_the_onset_and_a_quasistatic_run_follows(tmp_path):
    from mdwrinkle.config.schema import default_system

    base = default_system()
    blind = stability.linear_onset(base.model, max_strain=0.2)
    system = base.replace(model={"extra": {"quartic_rungs": {"V4": QUARTIC_V4}}},
                          protocol={"kind": "quasistatic", "minimizer": "newton", "delta": 5e-4,
                                    "max_strain": 0.11, "report_every": 1000, "trajectory_every": 1000,
                                    "checkpoint_every": 1000})
    delta = system.protocol.delta
    predicted = stability.linear_onset(system.model, max_strain=system.protocol.max_strain)
    assert predicted.onset_strain - blind.onset_strain > 10 * delta
    summary = run_shrink(system, tmp_path)
    assert summary["linear_stability"]["onset_strain"] == predicted.onset_strain  # the run's own prediction
    onset = summary["first_generation"]
    assert onset is not None
    # the first step past s_c, or the next (the mode grows to the detection threshold)
    assert predicted.onset_strain <= onset["strain"] <= predicted.onset_strain + 2 * delta
    assert abs(onset["growing_mode"] - predicted.mode) <= 3


def test_the_circle_with_quartic_rungs_is_an_equilibrium_of_the_reference():
    model = small_model({"quartic_rungs": {"V4": 1e5}})
    for strain in (0.02, 0.1):
        r1, r2 = stability.circular_equilibrium(model, strain)
        assert (r1, r2) != stability.eq_sim_circle(model, strain)
        x = np.vstack((ring(r1, model.N), ring(r2, model.N)))
        forces = reference.forces(x, model, model.a2_at(strain))
        assert np.max(np.abs(forces)) < 1e-10 * model.V1


# ------------------------------------------------------------------ the test's own term, everywhere
def test_toy_term_openmm_numpy_and_finite_differences(diagonal_rungs):
    model = small_model({"diagonal_rungs": {"V5": 5.0}}, N=13, R0=3.0)
    x, a2 = crowded(model), model.a2_at(0.03)
    openmm_engine, numpy_engine = OpenMMEngine(model, "Reference"), ReferenceEngine(model)
    terms, terms_ref = openmm_engine.energy_terms(x, a2), numpy_engine.energy_terms(x, a2)
    assert set(terms) == set(terms_ref) == {*reference.TERMS, "diagonal_rungs"}
    assert terms_ref["diagonal_rungs"] > 1e-4
    scale = sum(abs(v) for v in terms_ref.values()) + model.N
    assert max(abs(terms[t] - terms_ref[t]) for t in terms) / scale < ENERGY_RTOL
    f, f_ref = openmm_engine.forces(x, a2), numpy_engine.forces(x, a2)
    assert np.max(np.abs(f - f_ref)) / (np.max(np.abs(f_ref)) + 1.0) < FORCE_RTOL
    assert finite_difference_deviation(x, model, a2) < EXTRA_FD_RTOL
    h = RingHessian(model).matrix(x, a2).toarray()
    assert np.max(np.abs(h - finite_difference_hessian(x, model, a2, step=1e-6))) <= EXTRA_HESSIAN_RTOL * np.max(np.abs(h))
    bare = RingHessian(small_model(N=13, R0=3.0)).matrix(x, a2).toarray()
    assert np.max(np.abs(h - bare)) > 1e3 * EXTRA_HESSIAN_RTOL * np.max(np.abs(h))


def test_toy_term_line_energy_is_the_engines(diagonal_rungs):
    model = small_model(TOY, N=13, R0=3.0)
    assert_line_energy_is_the_engines(model, crowded(model), model.a2_at(0.03), (0.0, 1e-3, 0.02, -0.01))


@pytest.mark.parametrize("extra", [TOY, TOUCHING], ids=["diagonal_rungs", "excluded_volume"])
def test_a_term_enters_the_linear_stability(extra, diagonal_rungs):
    """The circle with the term is an equilibrium of the reference forces, its mode spectrum
    is the spectrum of the full Hessian (finite differences of the forces), and the onset
    moves (the test's own term; the excluded volume where the circle feels it, inside its range)."""
    model = small_model(extra)
    blind = stability.linear_onset(small_model(), max_strain=0.5)
    predicted = stability.linear_onset(model, max_strain=0.5)
    assert abs(predicted.onset_strain - blind.onset_strain) > 0.005
    strains = (0.005, 0.03, predicted.onset_strain) if extra is TOY else (0.005, 0.015)
    for strain in strains:
        assert stability.circular_equilibrium(model, strain) != stability.eq_sim_circle(model, strain)
        r1, r2 = stability.circular_equilibrium(model, strain)
        x = np.vstack((ring(r1, model.N), ring(r2, model.N)))
        a2 = model.a2_at(strain)
        assert np.max(np.abs(reference.forces(x, model, a2))) < 1e-10 * model.V1
        full = np.linalg.eigvalsh(finite_difference_hessian(x, model, a2, step=1e-6))
        values = stability.mode_eigenvalues(model, strain)
        n = model.N
        modes = [values[0, :3], values[1, :3], values[1, :3]]  # the zero modes left out
        for k in range(2, n // 2 + 1):
            modes += [values[k]] * (1 if k == n // 2 else 2)
        blocks = np.sort(np.concatenate([*modes, np.zeros(3)]))
        np.testing.assert_allclose(blocks, full, rtol=0, atol=1e-6 * np.max(np.abs(full)))
    if extra is not TOY:
        return  # (its onset sits where the circle leaves the cut-off, 2nd derivative discontinuous)
    # the onset is where the lowest eigenvalue (with the term) crosses zero
    assert np.nanmin(stability.dispersion(model, predicted.onset_strain)) == pytest.approx(0.0, abs=1e-9)
    assert np.nanmin(stability.dispersion(small_model(), predicted.onset_strain)) < -1e-4


#: One short run of each protocol, with the toy term (test_engine_events.py's protocols,
#: max_strain past the onset with the term).
PROTOCOLS = {
    "quasistatic": {"kind": "quasistatic", "minimizer": "newton", "delta": 1e-3},
    "finite_rate": {"kind": "finite_rate", "scheme": "implicit", "rate": 1e-3, "delta": 1e-3},
    "paper_cg": {"kind": "paper_cg", "delta": 2e-3, "ftol": 1e-8},
}
NOISE = {"paper_cg": {"symmetry_breaking": "kick"}}
OUTPUTS = {"report_every": 1000, "trajectory_every": 1000, "checkpoint_every": 1000}
#: Strain past the term's s_c (0.0829, n_c = 24; 0.0650 without it) at which each protocol's run stops.
PAST_ONSET = {"quasistatic": 0.02, "finite_rate": 0.08, "paper_cg": 0.008}


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_toy_term_runs_on_every_protocol_with_both_engines(protocol, diagonal_rungs, tmp_path):
    model = small_model(TOY)
    onset = stability.linear_onset(model, max_strain=0.5).onset_strain
    summaries = {}
    for engine in ("openmm", "reference"):
        system = system_from_dict({"model": dataclasses.asdict(model) | {"extra": TOY},
                                   "noise": NOISE.get(protocol, {}),
                                   "protocol": {**PROTOCOLS[protocol], **OUTPUTS, "engine": engine,
                                                "platform": "Reference",
                                                "max_strain": round(onset + PAST_ONSET[protocol], 3)}})
        summaries[engine] = run_shrink(system, tmp_path / engine)
    openmm_run, reference_run = summaries["openmm"], summaries["reference"]
    assert openmm_run["linear_stability"]["onset_strain"] == pytest.approx(onset)
    assert openmm_run["first_generation"] is not None
    assert openmm_run["first_generation"]["strain"] >= onset - PROTOCOLS[protocol]["delta"]
    for event in ("first_generation", "second_generation", "breakdown"):
        a, b = openmm_run[event], reference_run[event]
        assert (a is None) == (b is None), event
        if a is not None:
            assert abs(a["strain"] - b["strain"]) <= EVENT_STRAIN_ATOL, event
            assert a.get("mode") == b.get("mode"), event


class OneSidedRungs(DiagonalRungs):
    """The braces on one side only (outer i to inner i + 1): a torque on the circle."""

    name = "one_sided_rungs"

    def make_particles(self):
        n, cells = self.model.N, np.arange(self.model.N)
        return np.column_stack((cells, n + (cells + 1) % n))


def test_a_term_without_the_mirror_symmetry_is_refused_by_the_stability():
    registry.register(OneSidedRungs, parameters=dataclasses.make_dataclass(
        "OneSidedParameters", [], bases=(DiagonalRungParameters,), frozen=True,
        namespace={"section": "model.extra.one_sided_rungs"}))
    try:
        model = small_model({"one_sided_rungs": {}})
        with pytest.raises(ParameterError, match=r"^model.extra.one_sided_rungs: the term exerts a "
                                                 r"tangential force on the circle"):
            stability.linear_onset(model)
    finally:
        registry.unregister("one_sided_rungs")


# ------------------------------------------------------------------ where a term acts
def test_acts_at_is_any_active_compound_term_and_only_there():
    """The excluded volume acts exactly where a compound term is inside its cut-off (the
    neighbour list's answer against every term's distance); the default contract says so
    from active_rows, and a term that acts everywhere always acts."""
    model = small_model({"excluded_volume": {"sigma": 0.2}})
    term = registry.terms_of(model)[0]
    circle = initial_positions(model)
    assert not term.acts_at(circle) and not Term.acts_at(term, circle)
    rng = np.random.default_rng(7)
    seen = set()
    states = [circle + rng.normal(scale=1e-3, size=circle.shape)] + [crowded(model, gap=g) for g in (0.2, 0.5, 0.8)]
    for x in states:
        expected = bool(term.active_rows(x[term.particles]).any())
        assert term.acts_at(x) == expected == Term.acts_at(term, x)
        seen.add(expected)
    assert seen == {True, False}
    toy = registry.terms_of(small_model({"quartic_rungs": {"V4": 1.0}}))[0]
    assert toy.acts_at(circle)


def test_a_trimmed_band_is_the_same_matrix_in_fewer_diagonals():
    """Where the excluded volume does not act, the trimmed band of I + dt H is that of
    Eq. (sim) alone (its width, its entries); in contact it holds the term's Hessian too;
    both solve like the full band."""
    model = small_model({"excluded_volume": {"sigma": 0.2}})
    alone = RingHessian(small_model())
    hessian = RingHessian(model)
    assert hessian.bandwidth > alone.bandwidth
    rng = np.random.default_rng(2)
    a2, dt = model.a2_at(0.03), 0.05
    for x, in_contact in ((initial_positions(model) + rng.normal(scale=1e-3, size=(2 * model.N, 2)), False),
                          (crowded(model, gap=0.2), True)):
        full = hessian.banded(x, a2, dt)
        trimmed = hessian.banded(x, a2, dt, trim=True)
        if in_contact:
            assert trimmed.shape[0] >= alone.bandwidth + 1
            assert np.any(full[-alone.bandwidth - 1:] != alone.banded(x, a2, dt))
        else:
            assert trimmed.shape[0] == alone.bandwidth + 1
            np.testing.assert_array_equal(trimmed, alone.banded(x, a2, dt))
        np.testing.assert_array_equal(trimmed, full[full.shape[0] - trimmed.shape[0]:])
        assert not np.any(full[:full.shape[0] - trimmed.shape[0]])
        rhs = rng.normal(size=full.shape[1])
        shift = 2.0 * np.abs(full).sum()   # a diagonally dominant, positive definite shift of both
        solve = []
        for band in (full.copy(), trimmed.copy()):
            band[-1] += shift
            solve.append(scipy.linalg.cho_solve_banded((scipy.linalg.cholesky_banded(band), False), rhs))
        np.testing.assert_allclose(solve[1], solve[0], rtol=1e-12, atol=1e-12 * np.max(np.abs(solve[0])))


def test_the_openmm_engine_leaves_out_only_a_term_that_does_not_act(monkeypatch):
    """Energy and forces with the term's force group left out where it does not act are
    those of all the groups; in contact the group is evaluated."""
    model = small_model({"excluded_volume": {"sigma": 0.2}})
    engine = OpenMMEngine(model, platform="Reference")
    groups = []
    original = engine.rings._state
    monkeypatch.setattr(engine.rings, "_state", lambda **what: groups.append(what.get("groups")) or original(**what))
    a2 = model.a2_at(0.03)
    for x in (initial_positions(model), crowded(model, gap=0.2)):
        energy, forces = engine.energy_and_forces(x, a2)
        engine.rings.set_positions(x)
        everything = engine.rings.energy_and_forces(-1)
        assert energy == pytest.approx(everything[0], rel=1e-14, abs=1e-14)
        np.testing.assert_allclose(forces, everything[1], rtol=0, atol=1e-13 * np.max(np.abs(everything[1])))
        assert engine.energy(x, a2) == pytest.approx(energy, rel=1e-14, abs=1e-14)
    left_out, evaluated = groups[0], groups[3]
    assert left_out != -1 and evaluated == -1

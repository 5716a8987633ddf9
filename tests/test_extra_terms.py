"""The terms of [model.extra] (mdwrinkle.model.terms): OpenMM force vs NumPy reference
(energy, forces), reference forces vs finite differences of its energy, the banded
Hessian vs finite differences of the forces, and the Newton and implicit steps on them."""

import dataclasses

import numpy as np
import pytest

from mdwrinkle.model import reference
from mdwrinkle.model.engine import OpenMMEngine, ReferenceEngine
from mdwrinkle.errors import ParameterError
from mdwrinkle.detect.events import chains_cross
from mdwrinkle.protocols.finite_rate.integrators import LinearlyImplicitStepper, RingHessian
from mdwrinkle.protocols.quasistatic.newton import NewtonMinimizer
from mdwrinkle.config.schema import ExtraTerms, ModelParameters, system_from_dict
from mdwrinkle.model.terms.parameters import ExcludedVolumeParameters, QuarticRungParameters
from mdwrinkle.theory.stability import circular_equilibrium
from mdwrinkle.model.geometry import ring
from helpers.parity import finite_difference_deviation, finite_difference_hessian
from helpers.tolerances import ENERGY_RTOL, EXTRA_FD_RTOL, EXTRA_HESSIAN_RTOL, FORCE_RTOL

VOLUME = ExcludedVolumeParameters(epsilon=0.7, sigma=0.2, window=2)
QUARTIC = QuarticRungParameters(V4=40.0)
EXTRAS = {
    "excluded_volume": ExtraTerms(excluded_volume=VOLUME),
    "quartic_rungs": ExtraTerms(quartic_rungs=QUARTIC),
    "both": ExtraTerms(excluded_volume=VOLUME, quartic_rungs=QUARTIC),
}
#: As tests/test_parity.py: constants unlike the defaults, a thick membrane (a3 = 0.4)
#: against the repulsion's reach 2^(1/6) 0.2 = 0.22, so the circle does not feel it.
MODEL = ModelParameters(N=13, R0=3.0, a3=0.4, J=1.7, V1=50.0, V2=2.5, V3=31.0, bending="bond")


def crowded(model, seed=5):
    """Rings with the inner chain pushed out towards the outer one: many particle-segment
    distances inside the repulsion's range (and none at zero)."""
    from helpers.rings import perturbed_rings

    x = perturbed_rings(model, 0.04, seed)
    n = model.N
    x[n:] *= (model.R0 + 0.55 * model.a3) / model.R0  # a gap of 0.18 against a reach of 0.22
    return x


@pytest.mark.parametrize("which", EXTRAS)
@pytest.mark.parametrize("platform", ("Reference", "CPU"))
def test_openmm_extra_terms_match_the_numpy_reference(which, platform):
    model = dataclasses.replace(MODEL, extra=EXTRAS[which])
    x, a2 = crowded(model), model.a2_at(0.03)
    openmm_engine, numpy_engine = OpenMMEngine(model, platform), ReferenceEngine(model)
    terms, terms_ref = openmm_engine.energy_terms(x, a2), numpy_engine.energy_terms(x, a2)
    assert set(terms) == set(terms_ref) == set(reference.TERMS) | set(model.extra.names)
    for name in model.extra.names:
        assert terms_ref[name] > 1e-3  # the configuration exercises the term
    scale = sum(abs(v) for v in terms_ref.values()) + model.N
    assert max(abs(terms[t] - terms_ref[t]) for t in terms) / scale < ENERGY_RTOL
    f, f_ref = openmm_engine.forces(x, a2), numpy_engine.forces(x, a2)
    assert np.max(np.abs(f - f_ref)) / (np.max(np.abs(f_ref)) + 1.0) < FORCE_RTOL
    # and the extra terms change the forces (the comparison is not of Eq. (sim) alone)
    bare = reference.forces(x, MODEL, a2)
    assert np.max(np.abs(f_ref - bare)) > 1e-3 * np.max(np.abs(bare))


@pytest.mark.parametrize("which", EXTRAS)
def test_reference_extra_forces_are_minus_the_energy_gradient(which):
    model = dataclasses.replace(MODEL, extra=EXTRAS[which])
    assert finite_difference_deviation(crowded(model), model, model.a2_at(0.03)) < EXTRA_FD_RTOL


@pytest.mark.parametrize("which", EXTRAS)
def test_banded_hessian_includes_the_extra_terms(which):
    model = dataclasses.replace(MODEL, extra=EXTRAS[which])
    x, a2 = crowded(model), model.a2_at(0.03)
    h = RingHessian(model).matrix(x, a2).toarray()
    fd = finite_difference_hessian(x, model, a2, step=1e-6)
    assert np.max(np.abs(h - fd)) <= EXTRA_HESSIAN_RTOL * np.max(np.abs(h))
    bare = RingHessian(MODEL).matrix(x, a2).toarray()
    assert np.max(np.abs(h - bare)) > 1e3 * EXTRA_HESSIAN_RTOL * np.max(np.abs(h))


def test_newton_and_implicit_steps_stay_stable_with_the_extra_terms():
    """Newton relaxes a crowded state with both terms to the tolerance (a minimum, no
    crossing); the implicit scheme, at a step far beyond explicit Euler's limit, holds a
    shrinking state finite and uncrossed."""
    model = dataclasses.replace(MODEL, N=40, R0=6.0, extra=EXTRAS["both"])
    x, a2 = crowded(model), model.a2_at(0.05)
    engine = OpenMMEngine(model, "Reference")
    result = NewtonMinimizer(model, engine=engine).minimize(x, a2, 1e-8)
    assert result.converged and not result.saddle and not chains_cross(result.positions)
    e_start, e_end = engine.energy(x, a2), engine.energy(result.positions, a2)
    assert e_end < e_start
    stepper = LinearlyImplicitStepper(model, result.positions, rate=1e-3, dt=0.5, temperature=0.0,
                                      seed=0, jacobian_every=5, strain_offset=0.05, engine=engine)
    stepper.advance(200)
    assert np.all(np.isfinite(stepper.positions)) and not chains_cross(stepper.positions)
    assert stepper.strain == pytest.approx(0.15)


def test_extra_terms_are_validated_keys_of_the_system_file():
    system = system_from_dict({"model": {"extra": {"excluded_volume": {"sigma": 0.1},
                                                   "quartic_rungs": {}}}})
    assert system.model.extra.names == ("excluded_volume", "quartic_rungs")
    assert system.model.extra.quartic_rungs.V4 == QuarticRungParameters().V4
    assert system_from_dict(system.to_dict()) == system
    assert system_from_dict({}).to_dict()["model"]["extra"] == {}  # none on
    for bad, message in (
        ({"excluded_volume": {"sigma": -1}}, r"model.extra.excluded_volume.sigma: got -1.0; accepted: a finite number > 0"),
        ({"excluded_volume": {"width": 1}}, r"model.extra.excluded_volume.width: unknown key; accepted keys: epsilon, sigma, window"),
        ({"springs": {}}, r"model.extra.springs: unknown key; accepted keys: excluded_volume, quartic_rungs"),
        ({"quartic_rungs": 3}, r"model.extra.quartic_rungs: expected a table, got int 3"),
    ):
        with pytest.raises(ParameterError, match=message):
            system_from_dict({"model": {"extra": bad}})
    with pytest.raises(ParameterError, match=r"model.extra.excluded_volume.window: got 5 with N = 10; accepted: 1 <= window <= \(N - 2\) // 2 = 4"):
        system_from_dict({"model": {"N": 10, "extra": {"excluded_volume": {"window": 5}}}})


def test_excluded_volume_vanishes_on_the_circle():
    """With 2^(1/6) sigma < a3 the circular branch of Eq. (sim) does not feel the repulsion,
    so the linear stability of the circle stays that of Eq. (sim)."""
    model = dataclasses.replace(MODEL, N=40, R0=6.0, extra=EXTRAS["excluded_volume"])
    for strain in (0.0, 0.05):
        r1, r2 = circular_equilibrium(model, strain)
        x = np.vstack((ring(r1, model.N), ring(r2, model.N)))
        assert reference.energy_terms(x, model, model.a2_at(strain))["excluded_volume"] == 0.0

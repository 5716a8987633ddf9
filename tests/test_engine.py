"""The run's one engine (mdwrinkle.model.engine): OpenMM (Reference, CPU) against the NumPy
reference engine, through the engine interface every stepper uses."""

import dataclasses

import numpy as np
import pytest

from mdwrinkle.model.engine import OpenMMEngine, ReferenceEngine, make_engine
from mdwrinkle.errors import ParameterError
from mdwrinkle.config.schema import ModelParameters, system_from_dict
from helpers.tolerances import ENERGY_RTOL, FORCE_RTOL

PLATFORMS = ("Reference", "CPU")
#: Constants unlike the defaults (as in test_parity.py): a swapped V or a missing factor shows.
MODEL = ModelParameters(N=13, R0=3.0, a3=0.4, J=1.7, V1=50.0, V2=2.5, V3=31.0)


def _system(engine="openmm", platform="Reference", **model):
    return system_from_dict({"model": {**dataclasses.asdict(MODEL), **model},
                             "protocol": {"engine": engine, "platform": platform}})


def _states(model, seed=3):
    """A nearly circular state and a wrinkled one, at two inner rest lengths."""
    from helpers.rings import perturbed_rings

    return [(perturbed_rings(model, scale * model.a3, seed), model.a2_at(strain))
            for scale in (1e-6, 0.3) for strain in (0.0, 0.07)]


def test_make_engine_follows_protocol_engine():
    assert isinstance(make_engine(_system("openmm")), OpenMMEngine)
    assert isinstance(make_engine(_system("reference")), ReferenceEngine)
    assert make_engine(_system("openmm", "CPU")).describe() == {"engine": "openmm", "platform": "CPU"}
    with pytest.raises(ParameterError, match=r"protocol.engine: got 'lammps'; accepted: one of 'openmm', 'reference'"):
        system_from_dict({"protocol": {"engine": "lammps"}})


@pytest.mark.parametrize("platform", PLATFORMS)
@pytest.mark.parametrize("bending", ("neighbor", "bond"))
def test_openmm_engine_matches_reference_engine(platform, bending):
    """Energy (total, by term) and forces of the same states; a2 changed between calls
    goes through the context's one parameter."""
    openmm_engine = make_engine(_system("openmm", platform, bending=bending))
    reference_engine = make_engine(_system("reference", bending=bending))
    for positions, a2 in _states(openmm_engine.model):
        e, f = openmm_engine.energy_and_forces(positions, a2)
        e_ref, f_ref = reference_engine.energy_and_forces(positions, a2)
        terms = openmm_engine.energy_terms(positions, a2)
        terms_ref = reference_engine.energy_terms(positions, a2)
        scale = sum(abs(v) for v in terms_ref.values()) + MODEL.N
        assert terms.keys() == terms_ref.keys()
        assert max(abs(terms[t] - terms_ref[t]) for t in terms) / scale < ENERGY_RTOL
        assert abs(e - e_ref) / scale < ENERGY_RTOL
        assert abs(openmm_engine.energy(positions, a2) - e) / scale < ENERGY_RTOL
        assert np.max(np.abs(f - f_ref)) / (np.max(np.abs(f_ref)) + 1.0) < FORCE_RTOL
        np.testing.assert_array_equal(openmm_engine.forces(positions, a2), f)
        assert openmm_engine.rings.a2 == a2


def test_energy_and_forces_is_one_force_evaluation(monkeypatch):
    """One getState for energy and forces together (the speed of every stepper)."""
    engine = make_engine(_system("openmm"))
    calls = []
    real = engine.rings.context.getState

    def counting(**what):
        calls.append(what)
        return real(**what)

    monkeypatch.setattr(engine.rings.context, "getState", counting)
    positions, a2 = _states(engine.model)[1]
    engine.energy_and_forces(positions, a2)
    assert calls == [{"getEnergy": True, "getForces": True, "groups": -1}]   # no term: every group

"""The parity measures catch the errors they exist for.

Each test plants one error (a factor 2 in k, a wrong neighbour index in the
bending term, a sign error in a force) and checks that the deviation it causes
is far above the tolerance that the parity tests use.
"""

import dataclasses

import pytest

from mdwrinkle.model import openmm_system

from mdwrinkle.model import reference
from mdwrinkle.model.openmm_system import OpenMMRings
from mdwrinkle.config.schema import ModelParameters
from helpers.parity import energy_deviation, finite_difference_deviation, force_deviation
from helpers.tolerances import ENERGY_RTOL, FD_RTOL, FORCE_RTOL

MODEL = ModelParameters(N=13, R0=3.0, a3=0.4, J=1.7, V1=50.0, V2=2.5, V3=31.0)
MARGIN = 1e3  # a planted error must exceed the tolerance by this factor


@pytest.fixture
def rings_setup(make_rings):
    positions = make_rings(MODEL, 0.3 * MODEL.a3, seed=11)
    return positions, MODEL.a2_at(0.02)


def test_factor_two_in_k_is_caught(rings_setup):
    positions, a2 = rings_setup
    rings = OpenMMRings(MODEL, positions, a2=a2, platform="Reference")
    rings.set_a2(a2)
    outer = rings.built.forces["outer_springs"]
    n = MODEL.N
    for i in range(n):  # k = V instead of 2V
        outer.setBondParameters(i, i, (i + 1) % n, MODEL.a1, MODEL.V1)
    outer.updateParametersInContext(rings.context)
    assert energy_deviation(rings, positions, MODEL, a2) > MARGIN * ENERGY_RTOL
    assert force_deviation(rings, positions, MODEL, a2) > MARGIN * FORCE_RTOL


@pytest.mark.parametrize("bending, wrong_offsets", [
    ("neighbor", (-1, 0, 1, 3)),
    ("neighbor", (-1, 0, 2, 2)),
    ("bond", (0, 1, 3)),
])
def test_wrong_neighbour_index_is_caught(rings_setup, monkeypatch, bending, wrong_offsets):
    positions, a2 = rings_setup
    model = dataclasses.replace(MODEL, bending=bending)
    spec = dict(openmm_system.BENDING_TERMS[bending], offsets=wrong_offsets)
    monkeypatch.setitem(openmm_system.BENDING_TERMS, bending, spec)
    rings = OpenMMRings(model, positions, a2=a2, platform="Reference")
    assert energy_deviation(rings, positions, model, a2) > MARGIN * ENERGY_RTOL
    assert force_deviation(rings, positions, model, a2) > MARGIN * FORCE_RTOL


def test_sign_error_in_a_force_is_caught(rings_setup):
    positions, a2 = rings_setup

    def forces_with_rung_sign_error(x, model, a):
        f = reference.forces(x, model, a)
        rung_force = -reference._rungs(x[: model.N].T, x[model.N:].T, model.V3, model.a3, True)[1][0].T
        f[: model.N] -= 2 * rung_force  # the rung force on the outer chain flipped
        return f

    deviation = finite_difference_deviation(positions, MODEL, a2, forces=forces_with_rung_sign_error)
    assert deviation > MARGIN * FD_RTOL


def test_reordering_the_terms_changes_nothing(rings_setup, monkeypatch):
    """Forces are built and labelled by name: another group order gives the same energy by term."""
    positions, a2 = rings_setup
    expected = reference.energy_terms(positions, MODEL, a2)
    reordered = {term: group for group, term in enumerate(reversed(reference.TERMS))}
    monkeypatch.setattr(openmm_system, "FORCE_GROUPS", reordered)
    rings = OpenMMRings(MODEL, positions, a2=a2, platform="Reference")
    got = rings.energy_terms()
    assert set(got) == set(expected)
    for term in expected:
        assert got[term] == pytest.approx(expected[term], rel=ENERGY_RTOL, abs=ENERGY_RTOL * MODEL.N)
    for term, force in rings.built.forces.items():
        assert force.getForceGroup() == reordered[term]

"""Energy and force parity: OpenMM (Reference, CPU) vs the NumPy reference vs
finite differences vs the exact perfect ring.  In the manner of OpenMM's own
TestCustomCompoundBondForce: random configurations, every term, every force
component."""

import dataclasses

import numpy as np
import pytest

from mdwrinkle.model import reference
from mdwrinkle.model.geometry import initial_positions
from mdwrinkle.model.openmm_system import OpenMMRings
from mdwrinkle.config.schema import ModelParameters
from helpers.parity import energy_deviation, finite_difference_deviation, force_deviation
from helpers.tolerances import (
    ENERGY_RTOL,
    FD_RTOL,
    FORCE_RTOL,
    PERFECT_RING_BENDING_RTOL,
    PERFECT_RING_FORCE_ATOL,
    PERFECT_RING_STRETCH_ATOL,
)

BENDINGS = ("neighbor", "bond")
PLATFORMS = ("Reference", "CPU")
SIZES = (4, 5, 13, 200)  # 4 is the smallest N allowed
#: Perturbation per coordinate, relative to the rung length a3: a tiny one
#: (the regime of a quasi-static step) and a large one (wrinkled rings).
PERTURBATIONS = (1e-6, 0.3)
#: Constants unlike the defaults so that no two terms share a scale and a
#: swapped V or a missing factor shows.
MODEL = ModelParameters(N=4, R0=3.0, a3=0.4, J=1.7, V1=50.0, V2=2.5, V3=31.0)


def model_for(n, bending):
    return dataclasses.replace(MODEL, N=n, R0=MODEL.R0 * max(1.0, n / 20), bending=bending)


@pytest.mark.parametrize("platform", PLATFORMS)
@pytest.mark.parametrize("bending", BENDINGS)
@pytest.mark.parametrize("n", SIZES)
@pytest.mark.parametrize("perturbation", PERTURBATIONS)
def test_openmm_matches_reference(platform, bending, n, perturbation, make_rings):
    model = model_for(n, bending)
    positions = make_rings(model, perturbation * model.a3, seed=n)
    a2 = model.a2_at(0.013)
    rings = OpenMMRings(model, positions, a2=a2, platform=platform)
    assert energy_deviation(rings, positions, model, a2) < ENERGY_RTOL
    assert force_deviation(rings, positions, model, a2) < FORCE_RTOL


@pytest.mark.parametrize("platform", PLATFORMS)
@pytest.mark.parametrize("bending", BENDINGS)
def test_parity_after_changing_a2_in_context(platform, bending, make_rings):
    model = model_for(13, bending)
    positions = make_rings(model, 0.2 * model.a3, seed=3)
    rings = OpenMMRings(model, positions, platform=platform)
    for strain in (0.0, 0.05, 0.31):
        a2 = model.a2_at(strain)
        rings.set_a2(a2)
        assert energy_deviation(rings, positions, model, a2) < ENERGY_RTOL
        assert force_deviation(rings, positions, model, a2) < FORCE_RTOL


@pytest.mark.parametrize("bending", BENDINGS)
@pytest.mark.parametrize("n", (4, 13))
@pytest.mark.parametrize("perturbation", PERTURBATIONS)
def test_reference_forces_are_minus_energy_gradient(bending, n, perturbation, make_rings):
    model = model_for(n, bending)
    positions = make_rings(model, perturbation * model.a3, seed=7)
    assert finite_difference_deviation(positions, model, model.a2_at(0.02)) < FD_RTOL


@pytest.mark.parametrize("platform", PLATFORMS)
@pytest.mark.parametrize("bending", BENDINGS)
@pytest.mark.parametrize("n", (4, 200, 1000))
def test_perfect_ring_exact_energies(platform, bending, n):
    model = model_for(n, bending)
    positions = initial_positions(model)
    expected_bending = -n * model.J * np.cos(2 * np.pi / n)
    for terms in (
        reference.energy_terms(positions, model, model.a2_0),
        OpenMMRings(model, positions, platform=platform).energy_terms(),
    ):
        for stretch in ("outer_springs", "inner_springs", "rungs"):
            assert abs(terms[stretch]) < PERFECT_RING_STRETCH_ATOL
        assert terms["bending"] == pytest.approx(expected_bending, rel=PERFECT_RING_BENDING_RTOL)
    # and the perfect ring is an equilibrium: no force on any particle
    assert np.max(np.abs(reference.forces(positions, model, model.a2_0))) < PERFECT_RING_FORCE_ATOL


def test_zigzag_costs_no_bending_energy_under_neighbor_definition():
    """The literal 'neighbor' normal ignores a zigzag (mode N/2); 'bond' does not."""
    n = 40
    for bending, costs_energy in (("neighbor", False), ("bond", True)):
        model = model_for(n, bending)
        positions = initial_positions(model)
        outer = positions[:n]
        radial = outer / np.linalg.norm(outer, axis=1)[:, None]
        zigzag = positions.copy()
        zigzag[:n] += 0.01 * (-1.0) ** np.arange(n)[:, None] * radial
        change = (reference.energy_terms(zigzag, model, model.a2_0)["bending"]
                  - reference.energy_terms(positions, model, model.a2_0)["bending"])
        if costs_energy:
            assert change > 1e-4 * model.J
        else:
            assert abs(change) < 1e-12

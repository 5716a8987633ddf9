"""The softest modes from the engine's (OpenMM) forces against the exact linear stability."""

import numpy as np
import pytest

from mdwrinkle.model import reference
from mdwrinkle.model.geometry import ring
from mdwrinkle.model.engine import OpenMMEngine
from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.protocols.quasistatic.softmode import _column_groups, sparse_hessian, unstable_mode
from mdwrinkle.theory.stability import circular_equilibrium, dispersion, linear_onset


def circle(model, strain):
    r1, r2 = circular_equilibrium(model, strain)
    return np.vstack((ring(r1, model.N), ring(r2, model.N)))


@pytest.mark.parametrize("n", (5, 13, 29, 200))
def test_column_groups_are_a_distance_two_colouring(n):
    groups = _column_groups(n)
    assert sorted(np.concatenate(groups)) == list(range(n))
    for members in groups:
        for a in members:
            for b in members:
                if a != b:
                    assert min(abs(a - b), n - abs(a - b)) > 6


@pytest.mark.parametrize("bending", ("neighbor", "bond"))
def test_sparse_hessian_matches_dense_finite_differences(bending):
    model = ModelParameters(N=17, R0=4.0, J=0.7, V2=3.0, bending=bending)
    x = circle(model, 0.04) + np.random.default_rng(0).normal(scale=0.02, size=(34, 2))
    a2 = model.a2_at(0.04)
    h = sparse_hessian(OpenMMEngine(model, "Reference"), x, a2).toarray()
    dense = np.empty_like(h)
    step = 1e-5
    for j in range(h.shape[1]):
        e = np.zeros(x.size)
        e[j] = step
        e = e.reshape(x.shape)
        dense[:, j] = -(reference.forces(x + e, model, a2) - reference.forces(x - e, model, a2)).ravel() / (2 * step)
    # both central differences with h = 1e-5: agreement to ~1e-9 of the largest entry
    assert np.max(np.abs(h - 0.5 * (dense + dense.T))) < 1e-7 * np.max(np.abs(dense))


@pytest.mark.parametrize("bending, strain", [("neighbor", 0.05), ("bond", 0.05), ("neighbor", 0.0785)])
def test_softest_shape_mode_agrees_with_linear_stability(bending, strain):
    model = ModelParameters(N=60, R0=4.5, J=0.5, bending=bending)
    x = circle(model, strain)
    soft = unstable_mode(OpenMMEngine(model, "Reference"), x, model.a2_at(strain))
    lowest = dispersion(model, strain)
    modes = np.arange(len(lowest))
    n_min = int(modes[np.nanargmin(lowest)])
    assert soft.eigenvalue == pytest.approx(float(np.nanmin(lowest)), rel=1e-4, abs=1e-7)
    assert soft.mode == max(n_min, 2)


def test_past_the_onset_the_softest_mode_is_unstable_and_near_n_c():
    model = ModelParameters(N=200, J=0.1, V1=50.0, V2=50.0, V3=30.0, bending="bond")
    onset = linear_onset(model)
    strain = onset.onset_strain + 5e-4
    x = circle(model, strain)
    soft = unstable_mode(OpenMMEngine(model, "Reference"), x, model.a2_at(strain))
    assert soft.eigenvalue < 0 and abs(soft.mode - onset.mode) <= 2

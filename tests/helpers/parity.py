"""Parity measures between independent computations of Eq. (sim).

Each returns a relative deviation that tests compare with tests/helpers/tolerances.py;
the mutation tests check that a planted error pushes them far above it.
"""

import numpy as np

from mdwrinkle.model import reference
from mdwrinkle.model.openmm_system import OpenMMRings
from helpers.tolerances import FD_STEP


def energy_deviation(rings: OpenMMRings, positions, model, a2) -> float:
    ours = rings.energy_terms()
    ref = reference.energy_terms(positions, model, a2)
    scale = sum(abs(v) for v in ref.values()) + model.N
    return max(abs(ours[t] - ref[t]) for t in reference.TERMS) / scale


def force_deviation(rings: OpenMMRings, positions, model, a2) -> float:
    ref = reference.forces(positions, model, a2)
    return float(np.max(np.abs(rings.forces() - ref)) / (np.max(np.abs(ref)) + 1.0))


def finite_difference_deviation(positions, model, a2, forces=reference.forces) -> float:
    """Max |F - (-dE/dx by central differences)| relative to max |F| + 1."""
    analytic = forces(positions, model, a2)
    numeric = np.empty_like(analytic)
    for index in np.ndindex(positions.shape):
        plus, minus = positions.copy(), positions.copy()
        plus[index] += FD_STEP
        minus[index] -= FD_STEP
        numeric[index] = -(reference.energy(plus, model, a2) - reference.energy(minus, model, a2)) / (2 * FD_STEP)
    return float(np.max(np.abs(analytic - numeric)) / (np.max(np.abs(analytic)) + 1.0))


def finite_difference_hessian(positions, model, a2, step) -> np.ndarray:
    """The ``(4N, 4N)`` Hessian by central differences (``step``) of the reference forces."""
    x = np.asarray(positions, dtype=float)
    fd = np.empty((x.size, x.size))
    for k in range(x.size):
        y = x.ravel().copy()
        y[k] += step
        plus = reference.forces(y.reshape(x.shape), model, a2).ravel()
        y[k] -= 2 * step
        minus = reference.forces(y.reshape(x.shape), model, a2).ravel()
        fd[:, k] = -(plus - minus) / (2 * step)
    return fd

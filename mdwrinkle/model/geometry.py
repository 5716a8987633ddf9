"""Geometry of the two rings: the stress-free start, the seeded noise, chain views.

Positions are NumPy arrays of shape ``(2N, 2)``: the outer chain (chain 1,
particles ``0 .. N-1``) first, then the inner chain (chain 2, ``N .. 2N-1``);
particle ``i`` of one chain is joined by a rung to particle ``i`` of the other.
"""

from __future__ import annotations

import numpy as np

from mdwrinkle.config.schema import ModelParameters


def ring(radius: float, n: int, phase: float = 0.0) -> np.ndarray:
    """``n`` points on a circle of the given radius, counter-clockwise from angle ``phase``."""
    phi = phase + 2.0 * np.pi * np.arange(n) / n
    return radius * np.column_stack((np.cos(phi), np.sin(phi)))


def initial_positions(model: ModelParameters) -> np.ndarray:
    """The stress-free start: outer ring of radius R0 + a3, inner ring of radius R0.

    With the rest lengths of :class:`~mdwrinkle.config.schema.ModelParameters`
    every spring of Eq. (sim) is at its rest length here.
    """
    return np.vstack((ring(model.R0 + model.a3, model.N), ring(model.R0, model.N)))


def seeded_noise(n_particles: int, amplitude: float, seed: int, draw: int = 0) -> np.ndarray:
    """Gaussian in-plane displacements, shape ``(n_particles, 2)``, of RMS ``amplitude`` per particle.

    ``draw`` selects an independent stream for the same seed (the protocol uses
    draw 0 for the initial noise and the step number for each kick), so a run
    is reproducible step by step, also across a resume.
    """
    rng = np.random.default_rng([seed, draw])
    # each particle's 2D displacement has mean square amplitude**2
    return rng.normal(scale=amplitude / np.sqrt(2.0), size=(n_particles, 2))


def split_chains(positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Views ``(outer, inner)`` of a ``(2N, 2)`` position array."""
    n = positions.shape[0] // 2
    return positions[:n], positions[n:]


def to_xyz(positions: np.ndarray) -> np.ndarray:
    """Pad ``(M, 2)`` plane positions with ``z = 0`` for OpenMM and mdtraj."""
    return np.column_stack((positions, np.zeros(len(positions))))

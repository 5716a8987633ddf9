"""States of the rings for the parity tests."""

import numpy as np

from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.model.geometry import initial_positions


def perturbed_rings(model: ModelParameters, scale: float, seed: int) -> np.ndarray:
    """The stress-free rings moved by seeded Gaussian noise of ``scale`` per coordinate."""
    rng = np.random.default_rng(seed)
    return initial_positions(model) + rng.normal(scale=scale, size=(2 * model.N, 2))

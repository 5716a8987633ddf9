import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))  # tests/tolerances.py, tests/parity.py

from mdwrinkle.model.geometry import initial_positions  # noqa: E402
from mdwrinkle.config.schema import ModelParameters  # noqa: E402


def perturbed_rings(model: ModelParameters, scale: float, seed: int) -> np.ndarray:
    """The stress-free rings moved by seeded Gaussian noise of ``scale`` per coordinate."""
    rng = np.random.default_rng(seed)
    return initial_positions(model) + rng.normal(scale=scale, size=(2 * model.N, 2))


@pytest.fixture
def make_rings():
    return perturbed_rings

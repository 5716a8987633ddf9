"""Fixtures the test modules share; the code behind them is in tests/helpers/."""

import pytest

from helpers.rings import perturbed_rings
from helpers.sample_runs import finite_rate_run_with_reporters, wrinkling_quasistatic_run


@pytest.fixture
def make_rings():
    return perturbed_rings


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    """A small quasi-static run that wrinkles, made by ``mdwrinkle run`` without plots."""
    return wrinkling_quasistatic_run(tmp_path_factory.mktemp("outputs") / "run")


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """A small finite-rate run with two user reporters: ``(run, every_ten, dict_shape, folder)``."""
    return finite_rate_run_with_reporters(tmp_path_factory.mktemp("api") / "run")

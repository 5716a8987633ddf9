"""Fixtures the test modules share (the code behind them is in tests/helpers/), and the
``fast`` subset: ``pytest -m fast`` runs the modules of :data:`FAST_MODULES`, the
validation, the architecture, the theory, the parity of the engines and the terms, in
under a minute on 2 cores; the README's test command runs every test."""

import pytest

#: The modules of the ``fast`` subset: unit and parity tests, no whole protocol runs but
#: a few small ones.
FAST_MODULES = {
    "test_architecture", "test_bifurcation", "test_checks", "test_configuration",
    "test_continuum", "test_events", "test_files", "test_intact", "test_metrology",
    "test_parameters", "test_parity", "test_spectra", "test_stability", "test_summary",
    "test_terms",
}


def pytest_collection_modifyitems(items):
    for item in items:
        if item.module.__name__.rpartition(".")[2] in FAST_MODULES:
            item.add_marker(pytest.mark.fast)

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

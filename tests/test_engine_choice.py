"""The engine (``protocol.engine``) changes no result: every protocol on the OpenMM engine
and on the NumPy reference engine gets the same events (strain within EVENT_STRAIN_ATOL,
the same mode), and explicit Euler follows the same trajectory on both, on a small system."""

import numpy as np
import pytest

from mdwrinkle.model.geometry import initial_positions
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.protocols import make_stepper
from mdwrinkle.protocols.finite_rate.explicit_stepper import FiniteRateStepper
from mdwrinkle.protocols.finite_rate.implicit_stepper import ReferenceExplicitStepper
from helpers.tolerances import ENGINE_TRAJECTORY_ATOL, EVENT_STRAIN_ATOL

#: A finite-mode reading small enough for seconds: linear onset s_c = 0.065, n_c = 16.
MODEL = {"N": 48, "R0": 4.0, "a3": 0.3, "J": 0.005, "V1": 50.0, "V2": 2.0, "V3": 1.0,
         "bending": "bond"}
OUTPUTS = {"report_every": 1000, "trajectory_every": 1000, "checkpoint_every": 1000}
#: Measured (this file's systems, both engines alike): Newton first generation and
#: breakdown at 0.066; implicit finite rate 0.13 (n = 23); paper_cg 0.074 (n = 22).
#: minimizer = "lbfgs" is not here: the reference engine's L-BFGS is SciPy's L-BFGS-B
#: (OpenMM's LocalEnergyMinimizer needs a context), 10-18 s per kicked step at N = 48
#: against 0.1-0.2 s (both reach the events at 0.066, measured once).
PROTOCOLS = {
    "quasistatic_newton": {"kind": "quasistatic", "minimizer": "newton", "delta": 1e-3, "max_strain": 0.07},
    "finite_rate_implicit": {"kind": "finite_rate", "scheme": "implicit", "rate": 1e-3, "delta": 1e-3,
                             "max_strain": 0.135},
    "paper_cg": {"kind": "paper_cg", "delta": 2e-3, "max_strain": 0.076, "ftol": 1e-8},
}
NOISE = {"paper_cg": {"symmetry_breaking": "kick"}}


def system(protocol, engine):
    return system_from_dict({"model": MODEL, "noise": NOISE.get(protocol, {}),
                             "protocol": {**PROTOCOLS[protocol], **OUTPUTS, "engine": engine,
                                          "platform": "Reference"}})


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_both_engines_give_the_same_events(protocol, tmp_path):
    summaries = {engine: run_shrink(system(protocol, engine), tmp_path / engine)
                 for engine in ("openmm", "reference")}
    openmm_run, reference_run = summaries["openmm"], summaries["reference"]
    assert openmm_run["stepper"]["engine"] == "openmm" and reference_run["stepper"]["engine"] == "reference"
    assert openmm_run["first_generation"] is not None  # the system has events to compare
    for event in ("first_generation", "second_generation", "breakdown"):
        a, b = openmm_run[event], reference_run[event]
        assert (a is None) == (b is None), event
        if a is not None:
            assert abs(a["strain"] - b["strain"]) <= EVENT_STRAIN_ATOL, event
            assert a.get("mode") == b.get("mode"), event


def test_explicit_scheme_on_both_engines_follows_the_same_trajectory():
    """Explicit Euler in OpenMM's CustomIntegrator (openmm) and in NumPy (reference), with no
    noise: the same deterministic trajectory step for step, so the same events (measured
    at rate 1e-3: first generation 0.141, n = 23, breakdown 0.194 on both; too slow for
    the suite in NumPy)."""
    chosen = {"kind": "finite_rate", "scheme": "explicit", "rate": 1e-2, "delta": 2e-3, "max_strain": 0.2}
    steppers = []
    for engine in ("openmm", "reference"):
        s = system_from_dict({"model": MODEL, "noise": {"temperature": 0.0},
                              "protocol": {**chosen, "engine": engine, "platform": "Reference"}})
        start = initial_positions(s.model) + np.random.default_rng(1).normal(scale=1e-3, size=(96, 2))
        steppers.append(make_stepper(s, start))
    openmm_stepper, reference_stepper = steppers
    assert isinstance(openmm_stepper, FiniteRateStepper)
    assert isinstance(reference_stepper, ReferenceExplicitStepper)
    assert openmm_stepper.dt == reference_stepper.dt
    for strain in (0.01, 0.02):
        for stepper in steppers:
            stepper.advance(strain)
        assert np.max(np.abs(openmm_stepper.positions - reference_stepper.positions)) < ENGINE_TRAJECTORY_ATOL
    assert np.max(np.abs(openmm_stepper.positions - start)) > 1e3 * ENGINE_TRAJECTORY_ATOL

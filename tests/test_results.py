"""A run read back (mdwrinkle.runner.results: load_run, RunResult): every file, the events
as attributes, and a folder without a run."""

import numpy as np
import pytest

import mdwrinkle
from helpers.sample_runs import small_system
from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.files import OBSERVABLE_COLUMNS


def test_events_are_attributes_of_the_run_and_of_the_result(small_run):
    run, _, _, folder = small_run
    result = mdwrinkle.load_run(folder)
    assert run.first_generation is not None and run.breakdown is not None
    assert run.first_generation == result.first_generation == result.summary.first_generation
    assert run.breakdown == result.breakdown
    assert result.first_generation.strain > result.summary.linear_stability["onset_strain"]
    assert result.system == small_system()
    assert "first generation: s = " in repr(result)
    # a finite-rate run with a breakdown satisfies the schema too (tests/test_summary.py)
    import jsonschema

    from mdwrinkle.runner.summary import schema

    jsonschema.validate(result.as_dict(), schema(), cls=jsonschema.Draft202012Validator)


def test_load_run_reads_every_file(small_run):
    run, _, _, folder = small_run
    result = mdwrinkle.load_run(folder)
    obs = result.observables
    assert list(obs.columns) == list(OBSERVABLE_COLUMNS)
    assert obs.attrs["meanings"]["strain"] == OBSERVABLE_COLUMNS["strain"]
    assert obs.attrs["units"]["energy"] == "E"
    with np.load(folder / "spectra.npz") as data:
        assert np.array_equal(result.spectra["outer"], data["outer"])
        assert len(obs) == len(data["strain"])  # one spectra row per observables row
    traj = result.trajectory
    assert traj.n_frames == len(result.frame_strain) > 2
    assert np.array_equal(traj.time, result.frame_strain)
    # the frame at the breakdown is the final state (float32 Angstrom in the DCD: ~1e-6 nm)
    assert traj.time[-1] == pytest.approx(run.summary.breakdown.strain)
    final = result.final_state["positions"]
    assert np.max(np.abs(traj.xyz[-1, :, :2] - final)) < 1e-5
    assert np.all(traj.xyz[:, :, 2] == 0)


def test_load_run_of_a_folder_without_a_run(tmp_path):
    with pytest.raises(ParameterError, match=f"{tmp_path}: holds no summary.json"):
        mdwrinkle.load_run(tmp_path)

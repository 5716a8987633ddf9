"""The shrink run end to end: outputs read back, kill and resume, onset vs linear stability."""

import json

import mdtraj
import numpy as np
import pytest

from helpers.systems import SMALL
from mdwrinkle.cli import main
from runs import kill_after_first_checkpoint
from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.files import OBSERVABLE_COLUMNS, read_observables
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.runner.shrink_run import ShrinkRun, run_shrink
from mdwrinkle.theory.stability import linear_onset


def test_short_run_writes_every_output(tmp_path):
    summary = run_shrink(SMALL, tmp_path, progress=False)
    assert summary["status"] == "completed" and summary["steps"] == 30
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    for key in ("first_generation", "second_generation", "breakdown", "parameters", "versions",
                "conventions", "linear_stability"):
        assert key in on_disk
    assert on_disk["parameters"] == SMALL.to_dict()
    assert on_disk["versions"]["openmm"]

    obs = read_observables(tmp_path / "observables.csv")
    assert list(obs) == list(OBSERVABLE_COLUMNS)
    assert list(obs["step"]) == [0, 4, 8, 12, 16, 20, 24, 28]
    np.testing.assert_allclose(obs["strain"], obs["step"] * 1e-3)
    np.testing.assert_allclose(obs["a2"], SMALL.model.a2_0 * (1 - obs["strain"]), rtol=1e-12)
    assert np.all(obs["rms_force"][1:] <= summary["stepper"]["tolerance"] * SMALL.protocol.max_residual_factor)

    with np.load(tmp_path / "spectra.npz") as spectra:
        assert spectra["outer"].shape == (8, SMALL.model.N // 2 + 1)
        np.testing.assert_allclose(spectra["strain"], obs["strain"])

    with np.load(tmp_path / "final_state.npz") as final:
        positions = final["positions"]
        assert positions.dtype == np.float64 and positions.shape == (48, 2)
        assert float(final["a2"]) == pytest.approx(SMALL.model.a2_at(0.03), rel=1e-12)

    traj = mdtraj.load(str(tmp_path / "trajectory.dcd"), top=str(tmp_path / "topology.pdb"))
    assert traj.n_atoms == 48 and traj.topology.n_chains == 2
    assert traj.n_frames == 1 + 30 // 5  # the start and every 5th step
    np.testing.assert_allclose(traj.xyz[-1, :, :2], positions, atol=1e-5)  # float32 nm
    for name in ("rings.png", "spectra.png", "observables.png"):
        assert not (tmp_path / "plots" / name).exists()  # plots are drawn by the command


def test_resume_after_interruption_matches_uninterrupted_run(tmp_path):
    whole = run_shrink(SMALL, tmp_path / "whole")
    partial = run_shrink(SMALL, tmp_path / "split", max_steps=11)  # stops at step 11
    assert partial["steps"] == 11 and not partial["finished"]
    resumed = run_shrink(SMALL, tmp_path / "split")
    assert resumed["events"] == whole["events"] and resumed["steps"] == whole["steps"]
    for name in ("final_state.npz", "spectra.npz"):
        with np.load(tmp_path / "whole" / name) as a, np.load(tmp_path / "split" / name) as b:
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key])
    assert (tmp_path / "whole" / "observables.csv").read_bytes() == (tmp_path / "split" / "observables.csv").read_bytes()


def test_killed_process_resumes_to_the_same_final_state(tmp_path):
    slow = SMALL.replace(protocol={"max_strain": 0.2, "checkpoint_every": 5})
    arguments = kill_after_first_checkpoint(slow, tmp_path / "killed", tmp_path, wait=0.3)
    assert main(arguments) == 0
    whole = run_shrink(slow, tmp_path / "whole")
    with np.load(tmp_path / "whole" / "final_state.npz") as a, np.load(tmp_path / "killed" / "final_state.npz") as b:
        np.testing.assert_array_equal(a["positions"], b["positions"])
    killed = json.loads((tmp_path / "killed" / "summary.json").read_text())
    assert killed["events"] == whole["events"] and killed["finished"]
    assert mdtraj.load(str(tmp_path / "killed" / "trajectory.dcd"),
                       top=str(tmp_path / "killed" / "topology.pdb")).n_frames == 1 + 200 // 5


def test_resume_refuses_other_parameters(tmp_path):
    run_shrink(SMALL, tmp_path, max_steps=8)
    with pytest.raises(ParameterError, match=r"model.J: 0.5 in the folder, 0.7 now"):
        ShrinkRun(SMALL.replace(model={"J": 0.7}), tmp_path)


def test_nan_stops_the_run_and_keeps_what_was_written(tmp_path, monkeypatch):
    from mdwrinkle.protocols.quasistatic import relaxation

    run = ShrinkRun(SMALL.replace(protocol={"minimizer": "lbfgs"}), tmp_path)  # poisons its residuals
    original = relaxation.residuals
    calls = {"n": 0}

    def poisoned(forces):
        calls["n"] += 1
        return (float("nan"), float("nan")) if calls["n"] > 15 else original(forces)

    monkeypatch.setattr(relaxation, "residuals", poisoned)
    from mdwrinkle.errors import RunFailure

    with pytest.raises(RunFailure, match="NaN"):
        run.run()
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "NaN" in summary["message"]
    assert read_observables(tmp_path / "observables.csv")["step"][-1] >= 12
    assert (tmp_path / "final_state.npz").exists()


def test_bad_system_file_gives_one_line_error(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text("[model]\nN = 3\n")
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "model.N: got 3; accepted: an integer >= 4" in err
    assert main(["run", "--platform", "Warp", "--out", str(tmp_path / "o2")]) == 2
    assert "available: Reference" in capsys.readouterr().err


# ------------------------------------------------------------- onset vs theory
#: Tolerances of the simulated onset against the linear-stability prediction
#: at delta = 5e-4: the strain is within ONSET_STRAIN_WINDOW above s_c (one
#: kick interval plus the growth to the detection threshold), the mode within
#: ONSET_MODE_WINDOW of n_c.
ONSET_STRAIN_WINDOW = 0.01
ONSET_MODE_WINDOW = 3

ONSET_SYSTEMS = {
    # bond-normal bending, equal chain springs: a finite mode (n_c = 44, s_c = 0.119)
    "finite_mode": {"model": {"N": 200, "J": 0.1, "V1": 50.0, "V2": 50.0, "V3": 30.0, "bending": "bond"},
                    "protocol": {"max_strain": 0.135}},
    # the literal Fig. 5 model at N = 100: the lattice-scale zigzag (n_c = N/2 = 50, s_c = 0.0782;
    # detected at 0.081, n = 50, with L-BFGS). N = 200 (n_c = 100, s_c = 0.078) to 0.09 cost
    # 85 s with L-BFGS; N = 100 to 0.085 costs 13 s (the steps past the onset are the dear ones)
    "lattice_scale": {"model": {"N": 100, "J": 0.5}, "protocol": {"max_strain": 0.085}},
}


@pytest.mark.slow
@pytest.mark.parametrize("minimizer", ["lbfgs", "newton"])
@pytest.mark.parametrize("name", ONSET_SYSTEMS)
def test_detected_onset_agrees_with_linear_stability(name, minimizer, tmp_path):
    data = ONSET_SYSTEMS[name]
    protocol = {"delta": 5e-4, "report_every": 10, "trajectory_every": 50, "checkpoint_every": 1000,
                "platform": "Reference", "minimizer": minimizer, **data["protocol"]}
    system = system_from_dict({"model": data["model"], "protocol": protocol})
    prediction = linear_onset(system.model, max_strain=system.protocol.max_strain)
    assert prediction.onset_strain is not None
    summary = run_shrink(system, tmp_path)
    onset = summary["first_generation"]
    assert onset is not None, f"no onset up to {system.protocol.max_strain}; predicted {prediction}"
    assert prediction.onset_strain <= onset["strain"] + system.protocol.delta
    assert onset["strain"] <= prediction.onset_strain + ONSET_STRAIN_WINDOW
    assert abs(onset["growing_mode"] - prediction.mode) <= ONSET_MODE_WINDOW


def test_relaxation_diverging_through_a_crossing_is_a_breakdown(tmp_path, monkeypatch):
    """L-BFGS can run through the crossing into a singular state and fail there:
    that is recorded as the breakdown (and the onset), not as a failed run."""
    from mdwrinkle.errors import RunFailure
    from mdwrinkle.detect.events import chains_cross

    run = ShrinkRun(SMALL, tmp_path)
    relaxer = run.stepper.relaxer
    relax = relaxer.relax
    n = SMALL.model.N

    def diverging(a2, kick=None):
        if run.step < 9:
            return relax(a2, kick)
        crossed = relaxer.current.copy()
        crossed[n + 3] = 1.3 * crossed[3]  # inner particle 3 beyond the outer chain
        assert chains_cross(crossed)
        relaxer.failed = crossed  # where the planted failure stopped
        raise RunFailure("the minimizer stopped at RMS force 3e+03")

    monkeypatch.setattr(relaxer, "relax", diverging)
    summary = run.run()
    assert summary["status"] == "breakdown" and "diverged" in summary["message"]
    assert summary["breakdown"]["strain"] == pytest.approx(9e-3)
    assert summary["first_generation"]["strain"] == pytest.approx(9e-3)
    with np.load(tmp_path / "final_state.npz") as final:
        assert chains_cross(final["breakdown_positions"]) and not chains_cross(final["positions"])

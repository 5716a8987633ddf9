"""A run folder that is damaged, resumed, odd, overwritten or in use: every case one line,
nothing lost."""

import json
import subprocess
import sys
import zipfile

import numpy as np
import pytest

from helpers.scenarios import TINY, one_line, outputs_of, run_cli, system_file
from helpers.systems import SMALL
from mdwrinkle.cli import main
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.errors import FolderLocked, ParameterError
from mdwrinkle.runner.files import OBSERVABLE_COLUMNS
from mdwrinkle.runner.shrink_run import ShrinkRun, number_of_steps, run_shrink
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.runner.folder import MANIFEST_FILE, RUN_LOCK, RunFolder


@pytest.fixture
def interrupted(tmp_path):
    """A run stopped at step 11 (last checkpoint at step 11, as ``max_steps`` writes one)."""
    run_shrink(SMALL, tmp_path / "run", max_steps=11)
    return tmp_path / "run"


def test_observables_csv_is_plain_csv_with_one_line_ending(interrupted):
    run_shrink(SMALL, interrupted)  # resume to the end
    data = (interrupted / "observables.csv").read_bytes()
    assert b"\r" not in data
    table = np.genfromtxt(interrupted / "observables.csv", delimiter=",", names=True)
    assert table.dtype.names == tuple(OBSERVABLE_COLUMNS)
    assert list(table["step"]) == [0, 4, 8, 12, 16, 20, 24, 28]
    pandas = pytest.importorskip("pandas")
    frame = pandas.read_csv(interrupted / "observables.csv", comment="#")
    assert all(frame[c].dtype.kind in "fi" for c in OBSERVABLE_COLUMNS)


def test_resume_is_byte_identical(interrupted, tmp_path):
    run_shrink(SMALL, interrupted)
    run_shrink(SMALL, tmp_path / "whole")
    for name in ("observables.csv", "trajectory.dcd", "spectra.npz", "final_state.npz"):
        assert (interrupted / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def test_rows_written_after_the_checkpoint_are_cut_and_said(tmp_path):
    run = ShrinkRun(SMALL, tmp_path)
    run.run(max_steps=7)  # checkpoint at 7, rows 0 and 4
    with (tmp_path / "observables.csv").open("a") as handle:  # as a killed run leaves it
        handle.write("8,0.008,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1,1\n9,0.00")
    resumed = ShrinkRun(SMALL, tmp_path)
    assert any("cut 2 row(s)" in note for note in resumed.resume_notes)
    summary = resumed.run()
    assert any("cut 2 row(s)" in note for note in summary["resume_notes"])
    run_shrink(SMALL, tmp_path / "whole")
    assert (tmp_path / "observables.csv").read_bytes() == (tmp_path / "whole" / "observables.csv").read_bytes()


@pytest.mark.parametrize("damage, message", [
    (lambda f: (f / "observables.csv").unlink(), "observables.csv: missing"),
    (lambda f: (f / "observables.csv").write_text(",".join(OBSERVABLE_COLUMNS) + "\n"), "has 0 complete rows"),
    (lambda f: (f / "trajectory.dcd").unlink(), "trajectory.dcd: missing"),
    (lambda f: (f / "trajectory.dcd").write_bytes((f / "trajectory.dcd").read_bytes()[:300]), "trajectory.dcd"),
    (lambda f: (f / "checkpoint.npz").write_bytes((f / "checkpoint.npz").read_bytes()[:200]), "checkpoint.npz: damaged"),
    (lambda f: (f / "parameters.json").write_text("{not json"), "parameters.json: damaged"),
    (lambda f: (f / "parameters.json").write_text("[1, 2]"), "not a parameters file"),
    (lambda f: (f / "parameters.json").unlink(), "parameters.json: missing"),
])
def test_a_damaged_folder_is_refused_in_one_line(interrupted, capsys, damage, message):
    damage(interrupted)
    with pytest.raises(ParameterError, match=message):
        ShrinkRun(SMALL, interrupted)
    toml = interrupted.parent / "small.toml"
    toml.write_text("".join(f"[{s}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in t.items())
                            for s, t in SMALL.to_dict().items()))
    assert main(["run", str(toml), "--out", str(interrupted), "--quiet", "--no-plots"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message.split(":")[0] in err


def test_overwrite_starts_afresh_in_a_damaged_folder(interrupted):
    (interrupted / "checkpoint.npz").write_bytes(b"garbage")
    summary = run_shrink(SMALL, interrupted, overwrite=True)
    assert summary["status"] == "completed"
    with zipfile.ZipFile(interrupted / "checkpoint.npz"):
        pass


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    with pytest.raises(ParameterError, match="is a file, not a folder"):
        ShrinkRun(SMALL, tmp_path / "file")
    assert main(["run", "--out", str(tmp_path / "file")]) == 2


@pytest.mark.parametrize("max_strain, delta", [(0.99999999, 1e-5), (0.9999999999, 0.1), (0.12, 5e-4),
                                               (0.3, 0.1), (0.03, 1e-3)])
def test_the_last_step_never_passes_max_strain(max_strain, delta):
    system = SMALL.replace(protocol={"max_strain": max_strain, "delta": delta})
    steps = number_of_steps(system)
    assert steps * delta <= max_strain * (1 + 1e-12)
    assert (steps + 1) * delta > max_strain * (1 + 1e-12)
    assert system.model.a2_at(steps * delta) > 0


def test_a_run_up_to_nearly_full_strain_keeps_its_results(tmp_path):
    """max_strain close to 1: the steps stop short of a2 = 0, and the run ends with its outputs."""
    system = SMALL.replace(protocol={"max_strain": 0.9999999999, "delta": 0.1, "report_every": 1},
                           events={"crossing_window": 3})
    try:
        summary = run_shrink(system, tmp_path)
        assert summary["final_strain"] < 1
    except Exception as exc:  # a failure midway must still have written everything
        from mdwrinkle.errors import RunFailure

        assert isinstance(exc, RunFailure)
    for name in ("summary.json", "final_state.npz", "checkpoint.npz", "observables.csv"):
        assert (tmp_path / name).exists()


def test_stop_at_breakdown_false_runs_past_a_crossing(tmp_path, monkeypatch):
    """With stop_at_breakdown = false a crossing that the relaxation survives is recorded
    and the run goes on to max_strain."""
    from mdwrinkle.detect import events as events_module

    calls = {"n": 0}
    real = events_module.broken

    def crossing_at_step_5(positions, window=None):
        calls["n"] += 1
        return "crossing" if calls["n"] == 5 else real(positions, window)

    # the detector asks broken() at every look once its cheap proof of intact rings is off
    monkeypatch.setattr(events_module.IntactCertificate, "holds", lambda self, positions: False)
    monkeypatch.setattr(events_module, "broken", crossing_at_step_5)
    keep_going = SMALL.replace(protocol={"stop_at_breakdown": False})
    summary = run_shrink(keep_going, tmp_path / "go")
    assert summary["breakdown"]["strain"] == pytest.approx(5e-3)
    assert summary["status"] == "completed" and summary["steps"] == 30
    calls["n"] = 0
    stop = run_shrink(SMALL, tmp_path / "stop")
    assert stop["status"] == "breakdown" and stop["steps"] == 5


HOLD_LOCK = """
import sys, time
from mdwrinkle.runner.folder import MANIFEST_FILE, RUN_LOCK, RunFolder
from mdwrinkle.util.folder_lock import folder_lock
with folder_lock(sys.argv[1], RUN_LOCK):
    print("held", flush=True)
    time.sleep(600)
"""


@pytest.fixture
def held_folder(tmp_path):
    """A run folder whose lock another live process holds; yields (folder, its PID)."""
    folder = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(folder)],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        yield folder, holder.pid
    finally:
        holder.kill()
        holder.wait(timeout=30)


def test_a_second_run_or_a_plot_of_a_held_folder_is_refused_naming_the_holder(held_folder, tmp_path,
                                                                             capsys):
    """Scenarios 'two runs into the same --out both exit 0, interleaved rows' and
    '`plot` of a running run says "not a run folder?"'."""
    folder, pid = held_folder
    path = system_file(tmp_path, TINY)
    status, _, err = run_cli(["run", path, "--out", folder, "--quiet", "--no-plots"], capsys)
    assert status == 2 and f"being run by PID {pid}" in one_line(err)
    assert [p.name for p in folder.iterdir()] == [RUN_LOCK]  # nothing written
    with pytest.raises(FolderLocked, match=f"PID {pid}"):
        run_shrink(system_from_dict(TINY), folder)
    with pytest.raises(FolderLocked, match=f"PID {pid}"):
        ShrinkRun(system_from_dict(TINY), folder)  # the Python API too
    status, _, err = run_cli(["plot", folder], capsys)
    assert status == 2 and f"being run by PID {pid}" in one_line(err)
    assert [p.name for p in folder.iterdir()] == [RUN_LOCK]


def test_a_run_frees_its_folder_when_it_ends(tmp_path, capsys):
    folder = tmp_path / "run"
    run = ShrinkRun(system_from_dict(TINY), folder)
    assert (folder / RUN_LOCK).exists()  # held from the start
    run.run(max_steps=3)
    assert not (folder / RUN_LOCK).exists()  # and released when run() returns
    status, _, _ = run_cli(["run", system_file(tmp_path, system_from_dict(TINY).to_dict()), "--out",
                            folder, "--quiet", "--no-plots"], capsys)
    assert status == 0 and not (folder / RUN_LOCK).exists()


def test_overwrite_clears_the_old_outputs_before_anything_new(tmp_path, capsys):
    """Scenarios '--overwrite leaves the old checkpoint, summary, DCD and plots until the
    first checkpoint' and '--overwrite --no-plots keeps the old plots'."""
    folder = tmp_path / "run"
    system = system_from_dict(TINY)
    run_shrink(system, folder)
    RunFolder(folder).figures_folder()  # a figure of the run's (named in its manifest)
    RunFolder(folder).claim(["plots/rings.gif"])[0].write_bytes(b"old")
    (folder / ".trajectory.dcd.123.tmp.dcd").write_bytes(b"left by a killed writer")
    (folder / "notes.txt").write_text("the user's own file")
    ShrinkRun(system.replace(model={"J": 0.25}), folder, overwrite=True).close()  # killed before a step
    left = set(outputs_of(folder)) - {RUN_LOCK}  # a killed holder leaves its (free) lock file
    assert left == {"parameters.json", "observables.csv", "topology.pdb", "notes.txt",
                    MANIFEST_FILE}, left
    status, _, err = run_cli(["run", system_file(tmp_path, system.to_dict()), "--out", folder,
                              "--quiet", "--no-plots", "--overwrite"], capsys)
    assert status == 0, err
    assert not (folder / "plots").exists() and (folder / "notes.txt").exists()


def test_a_killed_overwrite_can_be_rerun(tmp_path, capsys):
    """Scenario 'a kill in that window makes the rerun crash (KeyError)'."""
    folder = tmp_path / "run"
    system = system_from_dict(TINY)
    run_shrink(system, folder)
    other = system.replace(model={"J": 0.25})
    ShrinkRun(other, folder, overwrite=True).close()  # the kill: parameters and header of the new run only
    status, _, err = run_cli(["run", system_file(tmp_path, other.to_dict()), "--out", folder,
                              "--quiet", "--no-plots"], capsys)
    assert status == 0, err
    assert RunSummary.read(folder).parameters["model"]["J"] == 0.25

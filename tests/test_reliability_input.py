"""Issue 29, items 4-6: every input validated before work, signals honoured inside long engine
calls (and forwarded by a sweep), a run folder read back as untrusted input.

Each test is one scenario of the issue; it ends in a correct result or in one line with the
documented exit status (2: bad input), never a traceback.  Signals are sent in the
foreground (subprocess + send_signal, or os.kill of this process at a chosen point); no
wall clock decides a test (helpers.timeouts.SAFETY_NET_S is a safety net only).
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest

from helpers.scenarios import FINITE, TINY, merged, one_line, outputs_of, run_cli, system_file
from helpers.timeouts import SAFETY_NET_S
from mdwrinkle.cli import error_status
from mdwrinkle.config.schema import default_system, system_from_dict
from mdwrinkle.errors import Interrupted, ParameterError
from mdwrinkle.runner.results import load_run
from mdwrinkle.runner.shrink_run import ShrinkRun, run_shrink
from mdwrinkle.runner.summary import RunSummary
from mdwrinkle.runner import untrusted
from mdwrinkle.util import stop_flag

# ------------------------------------------------------------------ helpers
#: An explicit finite-rate run whose every look is millions of OpenMM steps (seconds each).
SLOW_LOOKS = merged(FINITE, protocol={"rate": 4e-8, "max_strain": 0.002, "report_every": 1,
                                      "trajectory_every": 1, "checkpoint_every": 1})


def checkpoint_meta(folder: Path) -> dict:
    with np.load(folder / "checkpoint.npz") as data:
        return json.loads(str(data["meta"]))


def rewrite_checkpoint(folder: Path, change) -> None:
    """Rewrite ``checkpoint.npz`` with ``change(meta, arrays)`` applied."""
    with np.load(folder / "checkpoint.npz") as data:
        arrays = {k: data[k] for k in data.files}
    meta = json.loads(str(arrays.pop("meta")))
    change(meta, arrays)
    np.savez(folder / "checkpoint.npz", meta=np.array(json.dumps(meta)), **arrays)


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A finished TINY run (its system, its folder)."""
    system = system_from_dict(TINY)
    folder = tmp_path_factory.mktemp("finished") / "run"
    run_shrink(system, folder)
    return system, folder


@pytest.fixture(scope="module")
def unfinished(tmp_path_factory):
    """A TINY run stopped after 8 steps with a checkpoint (its system, its folder)."""
    system = system_from_dict(TINY)
    folder = tmp_path_factory.mktemp("unfinished") / "run"
    run_shrink(system, folder, max_steps=8)
    return system, folder


def copy_of(folder: Path, tmp_path: Path) -> Path:
    target = tmp_path / "copy"
    shutil.copytree(folder, target)
    (target / "run.lock").unlink(missing_ok=True)
    return target


# ------------------------------------------------------------------ 4. before work
def test_a_non_physical_metrology_row_is_named_with_its_accepted_range(tmp_path, capsys):
    """Scenario 'non-physical or out-of-range rows': R_f > R (a balloon that grew)."""
    from mdwrinkle.theory.metrology import synthetic_data, write_csv

    good = write_csv(synthetic_data(4, seed=1), tmp_path / "good.csv")
    lines = good.read_text().splitlines()
    header = next(i for i, line in enumerate(lines) if line.startswith("h,"))
    names = lines[header].split(",")
    row = lines[header + 2].split(",")
    row[names.index("R_f")] = repr(2.0 * float(row[names.index("R")]))
    lines[header + 2] = ",".join(row)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    status, _, err = run_cli(["metrology", bad], capsys)
    assert status == 2
    line = one_line(err)
    assert "column 'R_f' row 2" in line and "accepted: R_f <= R" in line


def test_an_excluded_volume_the_circle_already_feels_is_refused_before_work(tmp_path):
    system = system_from_dict(merged(TINY, model={"extra": {"excluded_volume": {"sigma": 0.29}}}))
    with pytest.raises(ParameterError, match=r"model\.extra\.excluded_volume\.sigma: .*accepted: "
                                             r"0 < sigma < a3 / 2\^\(1/6\)"):
        ShrinkRun(system, tmp_path / "run")
    assert not (tmp_path / "run").exists()  # before any work


def test_an_excluded_volume_window_that_misses_segments_in_range_is_refused(tmp_path):
    # N = 200, R0 = 3: segments of about 0.09, a range of 0.28 needs a window of 3
    data = merged(TINY, model={"N": 200, "extra": {"excluded_volume": {"sigma": 0.25, "window": 1}}})
    with pytest.raises(ParameterError, match=r"excluded_volume\.window: got 1.*accepted: window >= 3"):
        ShrinkRun(system_from_dict(data), tmp_path / "run")


def test_an_implicit_dt_that_fails_at_step_1_is_refused_before_work(tmp_path, capsys):
    """Scenario '--set model.V1=3e7 fails at step 1 (I + dt H is not positive definite)'.

    The automatic dt (growth rates at twice the onset) now runs this system; the
    issue's dt of 0.5 (the old automatic choice) is the one refused before work."""
    status, _, _ = run_cli(["run", "--set", "model.V1=3e7", "--max-strain", "0.001",
                            "--out", tmp_path / "auto", "--quiet", "--no-plots"], capsys)
    assert status == 0
    status, _, err = run_cli(["run", "--set", "model.V1=3e7", "--set", "protocol.dt=0.5",
                              "--max-strain", "0.001", "--out", tmp_path / "run", "--quiet",
                              "--no-plots"], capsys)
    assert status == 2
    line = one_line(err)
    assert "protocol.dt" in line and "I + dt H is not positive definite" in line
    assert "accepted: protocol.dt <=" in line
    assert not (tmp_path / "run" / "checkpoint.npz").exists()


def test_the_dt_the_refusal_names_runs(tmp_path):
    """The accepted dt of that refusal is one the run can make work (step 1 passes)."""
    from mdwrinkle.protocols.finite_rate.integrators import check_time_step_before_work

    system = default_system().replace(model={"V1": 3e7}, protocol={"max_strain": 0.001})
    with pytest.raises(ParameterError) as info:
        check_time_step_before_work(system, 0.5, 8)
    accepted = float(str(info.value).split("protocol.dt <= ")[1].split(" ")[0])
    check_time_step_before_work(system, accepted, 0)  # no refusal at the dt it names


def test_an_explicit_dt_of_billions_of_steps_per_look_is_refused_before_work(tmp_path, capsys):
    """Scenario 'V1 = 1e8 explicit: dt 1.25e-9, 2e9 OpenMM steps per look in one call'."""
    status, _, err = run_cli(["run", "--set", "model.V1=1e8", "--set", "protocol.scheme=explicit",
                              "--max-strain", "0.001", "--out", tmp_path / "run", "--quiet",
                              "--no-plots"], capsys)
    assert status == 2
    line = one_line(err)
    assert line.startswith("mdwrinkle run: error: protocol.delta") and "time steps per look" in line
    assert "protocol.scheme = 'implicit'" in line


def test_a_system_file_beyond_its_size_limit_is_refused(tmp_path, capsys):
    from mdwrinkle.config.schema import MAX_SYSTEM_FILE_BYTES

    path = system_file(tmp_path, TINY)
    path.write_text(path.read_text() + "#" * (MAX_SYSTEM_FILE_BYTES + 1) + "\n")
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    assert status == 2 and f"at most {MAX_SYSTEM_FILE_BYTES} bytes" in one_line(err)


def test_a_system_file_nested_too_deeply_is_one_line(tmp_path, capsys):
    path = tmp_path / "deep.toml"
    path.write_text("[model]\nN = " + "[" * 50_000 + "]" * 50_000 + "\n")
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    assert status == 2 and "nested too deeply" in one_line(err)


def test_json_and_npz_files_are_read_within_their_limits(tmp_path):
    path = tmp_path / "big.json"
    path.write_text(json.dumps({"x": "a" * 200}))
    with pytest.raises(ParameterError, match="accepted: a JSON file of at most 100 bytes"):
        untrusted.read_json(path, max_bytes=100)
    bomb = tmp_path / "bomb.npz"
    np.savez_compressed(bomb, zeros=np.zeros(100_000))  # 800 kB unpacked, ~1 kB packed
    assert bomb.stat().st_size < 10_000
    with pytest.raises(ParameterError, match="unpacks to"):
        untrusted.read_arrays(bomb, max_bytes=10_000)


# ------------------------------------------------------------------ 5. signals
def test_sigterm_during_a_long_openmm_call_checkpoints_within_the_call(tmp_path):
    """Scenario 'SIGTERM ignored for over 40 s during one integrator.step call': the look
    is millions of steps; the signal ends it with a checkpoint of the step before.  A signal
    that comes before the loop (the run still being built: one line, no checkpoint) is
    sent again to a fresh run, a little later."""
    path = system_file(tmp_path, SLOW_LOOKS)
    for attempt, wait in enumerate((0.5, 2.0, 6.0)):
        folder = tmp_path / f"run{attempt}"
        command = [sys.executable, "-m", "mdwrinkle.cli", "run", str(path), "--out", str(folder),
                   "--quiet", "--no-plots"]
        process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                   text=True)
        deadline = time.time() + SAFETY_NET_S
        while (not (folder / "parameters.json").exists() and process.poll() is None
               and time.time() < deadline):
            time.sleep(0.02)
        time.sleep(wait)  # into the first look
        process.send_signal(signal.SIGTERM)
        err = process.communicate(timeout=SAFETY_NET_S)[1]
        if process.returncode == 0:
            pytest.skip("the run finished before SIGTERM arrived")
        assert process.returncode == 143, err
        if (folder / "checkpoint.npz").exists():
            break
        assert one_line(err) == "mdwrinkle run: terminated (SIGTERM)"  # before the loop
    assert one_line(err).startswith("mdwrinkle run: terminated (SIGTERM) at step 0, during step 1")
    assert checkpoint_meta(folder)["step"] == 0
    assert RunSummary.read(folder).status == "running"


def _stop_inside_a_step(monkeypatch, at_call: int, signum=signal.SIGINT):
    """Make the ``at_call``-th look at the stop flag (inside a step) come after a signal."""
    original, calls = stop_flag.check, [0]

    def check():
        calls[0] += 1
        if calls[0] == at_call:
            os.kill(os.getpid(), signum)  # the run's handler runs here, in this thread
        original()

    monkeypatch.setattr(stop_flag, "check", check)
    return calls


PROTOCOLS = {
    "explicit_openmm": merged(FINITE, protocol={"rate": 2e-3}),
    "implicit": merged(FINITE, protocol={"scheme": "implicit", "dt": 0.02}),
    "quasistatic_lbfgs": TINY,
    "quasistatic_newton": merged(TINY, protocol={"minimizer": "newton"}),
    "paper_cg": merged(TINY, protocol={"kind": "paper_cg"}),
}


@pytest.mark.parametrize("name", sorted(PROTOCOLS))
def test_a_signal_inside_a_step_checkpoints_the_step_before_and_the_resume_is_identical(
        name, tmp_path, monkeypatch):
    """Each protocol's long loop looks at the stop flag; the checkpoint is of the last
    completed step and the rerun ends with the bytes of an uninterrupted run."""
    from mdwrinkle.protocols.finite_rate import explicit_stepper

    system = system_from_dict(PROTOCOLS[name])
    whole = tmp_path / "whole"
    run_shrink(system, whole)  # OpenMM's steps in chunks of its own choice
    # chunks of 7 OpenMM steps: the trajectory does not depend on how the steps are split
    monkeypatch.setattr(explicit_stepper, "FIRST_CHUNK", 7)
    monkeypatch.setattr(explicit_stepper, "next_chunk", lambda count, seconds, chunk: 7)
    calls = _stop_inside_a_step(monkeypatch, at_call=0)  # counts, never stops
    run_shrink(system, tmp_path / "counted")
    assert calls[0] > 4, "the stepper never looks at the stop flag"
    _stop_inside_a_step(monkeypatch, at_call=calls[0] // 2)
    folder = tmp_path / "interrupted"
    with pytest.raises(Interrupted, match="during step") as info:
        ShrinkRun(system, folder).run()
    assert info.value.signum == signal.SIGINT
    step = checkpoint_meta(folder)["step"]
    assert 0 <= step < system.protocol.max_strain / system.protocol.delta
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler and not stop_flag.requested()
    monkeypatch.undo()
    run_shrink(system, folder)
    assert RunSummary.read(folder).finished
    for file in ("observables.csv", "spectra.npz", "final_state.npz"):
        assert (folder / file).read_bytes() == (whole / file).read_bytes(), file
    # the trajectory: its frames, and its bytes (the DCD header holds no date)
    np.testing.assert_array_equal(untrusted.read_dcd_frames(folder / "trajectory.dcd"),
                                  untrusted.read_dcd_frames(whole / "trajectory.dcd"))
    assert (folder / "trajectory.dcd").read_bytes() == (whole / "trajectory.dcd").read_bytes()


def test_a_sweep_forwards_sigterm_and_its_points_checkpoint(tmp_path):
    """Scenario 'SIGTERM to a sweep SIGKILLs its workers without a checkpoint'."""
    path = system_file(tmp_path, SLOW_LOOKS)
    out = tmp_path / "sweep"
    command = [sys.executable, "-m", "mdwrinkle.cli", "sweep", str(path), "--set", "model.J=0.01,0.02",
               "--out", str(out), "--workers", "2", "--no-plot"]
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + SAFETY_NET_S
    while (len(list(out.glob("*/parameters.json"))) < 2 and process.poll() is None
           and time.time() < deadline):
        time.sleep(0.05)
    time.sleep(0.5)
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=SAFETY_NET_S)
    if process.returncode == 0:
        pytest.skip("the sweep finished before SIGTERM arrived")
    assert process.returncode == 143, err
    from mdwrinkle.sweep import read_table

    rows = read_table(out / "sweep.csv")
    assert [row["status"] for row in rows] == ["interrupted", "interrupted"]
    for row in rows:
        assert checkpoint_meta(Path(row["folder"]))["step"] == 0
        assert "checkpoint written" in row["message"]


def test_a_point_locked_by_an_overlapping_sweep_that_finished_it_is_not_reported_locked(
        tmp_path, monkeypatch):
    """Scenario 'two overlapping sweeps report a completed point as locked,False'."""
    from mdwrinkle import sweep

    base = system_from_dict(TINY)
    out = tmp_path / "sweep"
    real = sweep.run_point

    def the_other_sweep_holds_it(system_dict, folder, options=None):
        row = {**{c: None for c in sweep.COLUMNS}, "status": sweep.LOCKED, "finished": False,
               "message": "held by the other sweep", "reused": False, "folder": folder}
        run_shrink(system_from_dict(system_dict), folder)  # ... which finishes it meanwhile
        return row

    monkeypatch.setattr(sweep, "run_point", the_other_sweep_holds_it)
    rows = sweep.run_sweep(base, [{"model.J": 0.01}], out, workers=1)
    assert rows[0]["status"] == "completed" and rows[0]["finished"] is True
    table = sweep.read_table(out / "sweep.csv")
    assert table[0]["status"] == "completed" and table[0]["reused"] is True
    monkeypatch.setattr(sweep, "run_point", real)


# ------------------------------------------------------------------ 6. untrusted run folders
@pytest.mark.parametrize("name, key", [("final_state.npz", "positions"), ("spectra.npz", "outer"),
                                       ("trajectory_strain.npy", None)])
def test_an_object_array_in_a_run_folder_is_one_line_for_load_run_and_plot(
        name, key, finished, tmp_path, capsys):
    folder = copy_of(finished[1], tmp_path)
    hostile = np.array([{"a": 1}, None], dtype=object)
    if key is None:
        np.save(folder / name, hostile, allow_pickle=True)
    else:
        with np.load(folder / name) as data:
            arrays = {k: data[k] for k in data.files}
        arrays[key] = hostile
        np.savez(folder / name, **arrays)
    attribute = {"final_state.npz": "final_state", "spectra.npz": "spectra",
                 "trajectory_strain.npy": "frame_strain"}[name]
    with pytest.raises(ParameterError, match=f"{name}.*(object|damaged)"):
        getattr(load_run(folder), attribute)
    status, _, err = run_cli(["plot", folder], capsys)
    assert status == 2 and name in one_line(err)


@pytest.mark.parametrize("change, words", [
    (lambda s: s["events"]["first_generation"].update(strain="abc"), "events.first_generation.strain"),
    (lambda s: s.update(steps=-5), "steps"),
    (lambda s: s.update(status=["x"]), "status"),
])
def test_wrong_types_in_summary_json_are_one_line(change, words, tiny_run, tmp_path, capsys):
    """Scenario '"strain": "abc" in summary.json' (a run that wrinkles: conftest's tiny_run)."""
    folder = copy_of(tiny_run, tmp_path)
    summary = json.loads((folder / "summary.json").read_text())
    assert "first_generation" in summary["events"]
    change(summary)
    (folder / "summary.json").write_text(json.dumps(summary))
    with pytest.raises(ParameterError, match=words.replace(".", r"\.")):
        load_run(folder)
    status, _, err = run_cli(["plot", folder], capsys)
    assert status == 2 and words in one_line(err)


def test_deeply_nested_json_is_one_line_never_a_recursion_error(finished, tmp_path, capsys):
    folder = copy_of(finished[1], tmp_path)
    (folder / "summary.json").write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(ParameterError, match="nested deeper than"):
        load_run(folder)
    status, _, err = run_cli(["plot", folder], capsys)
    assert status == 2 and "nested deeper than" in one_line(err)


@pytest.mark.parametrize("step", [-5, "abc", None, 1e20, 10**20, True])
def test_a_checkpoint_step_out_of_range_or_of_another_type_is_refused(step, unfinished, tmp_path, capsys):
    """Scenario 'a checkpoint whose meta step is -5, "abc", null or 1e20'."""
    system, original = unfinished
    folder = copy_of(original, tmp_path)
    rewrite_checkpoint(folder, lambda meta, arrays: meta.update(step=step))
    before = outputs_of(folder)
    with pytest.raises(ParameterError, match=r"meta\.step is .*accepted: an integer in \[0, 10\]") as info:
        ShrinkRun(system, folder)
    assert error_status(info.value)[0] == 2  # the command line's one line, exit 2
    assert outputs_of(folder) == before  # nothing touched


def test_an_object_array_or_a_damaged_meta_in_the_checkpoint_is_refused(unfinished, tmp_path):
    system, original = unfinished
    folder = copy_of(original, tmp_path)
    rewrite_checkpoint(folder, lambda meta, arrays: arrays.update(stepper_current=np.array([None, 1])))
    with pytest.raises(ParameterError, match="checkpoint.npz.*(object|damaged)"):
        ShrinkRun(system, folder)
    folder = copy_of(original, tmp_path / "2")
    rewrite_checkpoint(folder, lambda meta, arrays: meta["reporters"]["observables"].update(rows=-1))
    with pytest.raises(ParameterError, match=r"meta\.reporters\.observables\.rows"):
        ShrinkRun(system, folder)
    folder = copy_of(original, tmp_path / "3")
    rewrite_checkpoint(folder, lambda meta, arrays: meta["detector"].update(band_edge="abc"))
    with pytest.raises(ParameterError, match="band_edge"):
        ShrinkRun(system, folder)
    folder = copy_of(original, tmp_path / "4")
    rewrite_checkpoint(folder, lambda meta, arrays: arrays.update(
        spectra_outer=arrays["spectra_outer"].ravel()))
    with pytest.raises(ParameterError, match="its spectra are not"):
        ShrinkRun(system, folder)


def test_resume_refuses_a_run_begun_under_another_version(unfinished, tmp_path):
    """Scenario 'after a package version change the run resumes silently' (the documented
    choice: refuse, naming both versions)."""
    import mdwrinkle

    system, original = unfinished
    folder = copy_of(original, tmp_path)
    parameters = json.loads((folder / "parameters.json").read_text())
    parameters["versions"]["mdwrinkle"] = "0.0.1"
    (folder / "parameters.json").write_text(json.dumps(parameters))
    with pytest.raises(ParameterError, match=f"begun under mdwrinkle '0.0.1', this is "
                                             f"'{mdwrinkle.__version__}'"):
        ShrinkRun(system, folder)


def test_resume_refuses_a_corrupted_kept_observables_row(unfinished, tmp_path):
    """Scenario 'a corrupted value in a kept observables.csv row is carried into the final file'."""
    system, original = unfinished
    folder = copy_of(original, tmp_path)
    meta = checkpoint_meta(folder)["reporters"]["observables"]
    assert meta["rows"] >= 2 and len(meta["rows_sha256"]) == 64
    lines = (folder / "observables.csv").read_text().splitlines(keepends=True)
    cells = lines[3].split(",")
    cells[4] = repr(float(cells[4]) * 1.5)  # the energy of the second row
    lines[3] = ",".join(cells)
    (folder / "observables.csv").write_text("".join(lines))
    with pytest.raises(ParameterError, match="differs from the checkpoint's checksum"):
        ShrinkRun(system, folder)
    # the rows untouched resume to the end
    folder = copy_of(original, tmp_path / "2")
    run_shrink(system, folder)
    assert RunSummary.read(folder).finished

"""Issue 20: each scenario of the second reliability probe, small and fast.

Every scenario ends in a correct result or in one line on stderr with the
exit status README.md documents (0 done, 2 bad input or a folder in use, 1 a
run that failed midway, 130 Ctrl-C, 143 SIGTERM), and nothing written before
is lost.  Tiny systems (N = 16, a few dozen steps) keep the module fast.
"""

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from mdwrinkle import cli
from mdwrinkle.errors import Diverged, FolderLocked, ParameterError
from mdwrinkle.runner.folder import RUN_LOCK
from mdwrinkle.runner.files import atomic_path, dcd_file
from mdwrinkle.config.schema import (
    EventParameters, ModelParameters, NoiseParameters, ProtocolParameters, SystemParameters,
    load_system, system_from_dict,
)
from mdwrinkle.runner.shrink_run import ShrinkRun, run_shrink
from mdwrinkle.protocols.registry import get_protocol
from mdwrinkle.runner.checks import check_state


def system_warnings(system):
    """The warnings of the system's protocol (its contract)."""
    return get_protocol(system.protocol.kind).warnings(system)
from mdwrinkle.protocols import make_stepper
from mdwrinkle.runner.summary import RunSummary

#: A quasi-static run of 10 steps (well under a second).
TINY = {"model": {"N": 16, "R0": 3.0},
        "protocol": {"kind": "quasistatic", "delta": 1e-3, "max_strain": 0.01, "report_every": 2,
                     "trajectory_every": 3, "checkpoint_every": 4}}

#: A finite-rate run of the same size (soft rungs, so that it goes unstable).
FINITE = {"model": {"N": 16, "R0": 3.0, "J": 0.01, "V3": 1.0},
          "protocol": {"kind": "finite_rate", "scheme": "explicit", "delta": 1e-3,
                       "max_strain": 0.01, "rate": 0.01, "report_every": 2, "trajectory_every": 3,
                       "checkpoint_every": 4}}


def toml(data: dict) -> str:
    return "".join(f"[{section}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items())
                   for section, values in data.items())


def merged(base: dict, **tables) -> dict:
    return {name: {**base.get(name, {}), **tables.get(name, {})} for name in {*base, *tables}}


def system_file(tmp_path: Path, data: dict, name: str = "system.toml") -> Path:
    path = tmp_path / name
    path.write_text(toml(data))
    return path


def run_cli(args: list[str], capsys) -> tuple[int, str, str]:
    status = cli.main([str(a) for a in args])
    out, err = capsys.readouterr()
    return status, out, err


def one_line(err: str) -> str:
    lines = [line for line in err.splitlines() if "warning:" not in line]
    assert len(lines) == 1, err
    return lines[0]


def outputs_of(folder: Path) -> dict[str, bytes]:
    return {p.relative_to(folder).as_posix(): p.read_bytes()
            for p in sorted(folder.rglob("*")) if p.is_file()}


# ---------------------------------------------------------------- numerics read as physics
@pytest.mark.parametrize("dt", [10.0, 0.006 * 3])
def test_explicit_dt_above_the_stability_limit_is_refused_before_any_work(tmp_path, capsys, dt):
    """Scenarios 'dt = 10 silently cut to 0.25' and 'dt just over the limit'."""
    system = system_from_dict(merged(FINITE, protocol={"dt": dt}))
    with pytest.raises(ParameterError, match=r"protocol\.dt: .*stability limit .*2 / lambda_max"):
        make_stepper(system, np.zeros((32, 2)))
    folder = tmp_path / "run"
    status, _, err = run_cli(["run", system_file(tmp_path, system.to_dict()), "--out", folder,
                              "--quiet", "--no-plots"], capsys)
    assert status == 2 and "protocol.dt" in one_line(err) and "stability limit" in err
    assert not (folder / "observables.csv").exists()


def test_just_over_the_limit_is_refused_and_just_under_runs(tmp_path):
    """Scenario 'dt = 0.006, just over the limit 0.005': the limit is the stepper's own."""
    system = system_from_dict(FINITE)
    limit = 2.0 / make_stepper(system, np.zeros((32, 2))).lambda_max
    over = system.replace(protocol={"dt": limit * 1.2})
    with pytest.raises(ParameterError, match=f"{limit:.4g}"):
        make_stepper(over, np.zeros((32, 2)))
    under = system.replace(protocol={"dt": limit * 0.5})
    summary = run_shrink(under, tmp_path / "under")
    assert summary["status"] == "completed"


def test_the_dt_asked_is_the_dt_used_and_stated(tmp_path, capsys):
    """Scenario 'dt silently cut': the time step is apart from delta (issue 18), so a dt
    that puts no whole number of steps in a delta runs as asked; summary.json and the
    header say so."""
    system = system_from_dict(FINITE)
    limit = 2.0 / make_stepper(system, np.zeros((32, 2))).lambda_max
    asked = limit * 0.45  # not a whole number of steps per delta
    path = system_file(tmp_path, system.replace(protocol={"dt": asked}).to_dict())
    status, out, _ = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    stepper = RunSummary.read(tmp_path / "run").stepper
    assert status == 0 and stepper["dt_requested"] == asked == stepper["dt"]
    assert f"dt = {asked:.4g}, a look every delta" in out and "(asked" not in out


def test_a_diverging_run_fails_and_is_never_an_event(tmp_path, capsys):
    """Scenarios 'temperature = 1e6 read as a first generation' and 'completed with an
    energy of 3e62' (stop_at_breakdown = false): exit 1, status failed, no event."""
    data = merged(FINITE, noise={"temperature": 1e6}, protocol={"stop_at_breakdown": False})
    folder = tmp_path / "hot"
    status, _, err = run_cli(["run", system_file(tmp_path, data), "--out", folder, "--quiet",
                              "--no-plots"], capsys)
    assert status == 1 and "diverged" in one_line(err)
    assert "thermal motion swamps the model" in err  # warned before
    summary = RunSummary.read(folder)
    assert summary.status == "failed" and summary.events == {} and summary.first_generation is None
    assert (folder / "checkpoint.npz").exists() and (folder / "observables.csv").exists()


def test_check_state_refuses_non_finite_and_runaway_rings():
    system = system_from_dict(TINY)
    from mdwrinkle.model.geometry import initial_positions

    good = initial_positions(system.model)
    check_state(good, system, 0.0)
    with pytest.raises(Diverged, match="no longer finite"):
        check_state(np.where(np.arange(32)[:, None] == 3, np.nan, good), system, 0.1)
    with pytest.raises(Diverged, match="beyond 4"):
        check_state(good * 1e31, system, 0.1)  # the 3e62 energy of the probe


def test_a_temperature_that_swamps_the_model_is_warned_about():
    assert system_warnings(system_from_dict(FINITE)) == []
    hot = system_from_dict(merged(FINITE, noise={"temperature": 1e6}))
    assert any("swamps" in w for w in system_warnings(hot))


def test_a_loose_ftol_is_warned_about_and_does_not_relax(tmp_path):
    """Scenario 'paper_cg with ftol = 1: one iteration per step, a residual of 0.02,
    completed': warned; and the warning's reason holds (sanity.FTOL_LOOSE)."""
    from mdwrinkle.runner.files import read_observables
    from mdwrinkle.protocols.paper_cg import FTOL_LOOSE

    data = merged(TINY, protocol={"kind": "paper_cg", "ftol": 1.0})
    assert any("ftol = 1 is too loose" in w for w in system_warnings(system_from_dict(data)))
    assert system_warnings(system_from_dict(merged(TINY, protocol={"kind": "paper_cg"}))) == []
    rows = {}
    for ftol in (1e-10, 10 * FTOL_LOOSE):
        folder = tmp_path / f"ftol{ftol:g}"
        run_shrink(system_from_dict(merged(data, protocol={"ftol": ftol})), folder)
        rows[ftol] = read_observables(folder / "observables.csv")
    loose, tight = rows[10 * FTOL_LOOSE], rows[1e-10]
    assert np.all(loose["work"][1:] == 1)  # one CG iteration per step
    assert loose["rms_force"][-1] > 100 * tight["rms_force"][-1]


# ---------------------------------------------------------------- one folder, one run
HOLD_LOCK = """
import sys, time
from mdwrinkle.runner.folder import RUN_LOCK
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
    (folder / "plots").mkdir()
    (folder / "plots" / "rings.gif").write_bytes(b"old")
    (folder / ".trajectory.dcd.123.tmp.dcd").write_bytes(b"left by a killed writer")
    (folder / "notes.txt").write_text("the user's own file")
    ShrinkRun(system.replace(model={"J": 0.25}), folder, overwrite=True)  # killed before a step
    left = set(outputs_of(folder)) - {RUN_LOCK}  # a killed holder leaves its (free) lock file
    assert left == {"parameters.json", "observables.csv", "topology.pdb", "notes.txt"}, left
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
    ShrinkRun(other, folder, overwrite=True)  # the kill: parameters and header of the new run only
    status, _, err = run_cli(["run", system_file(tmp_path, other.to_dict()), "--out", folder,
                              "--quiet", "--no-plots"], capsys)
    assert status == 0, err
    assert RunSummary.read(folder).parameters["model"]["J"] == 0.25


# ---------------------------------------------------------------- files
def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    """Scenario 'a killed plot leaves rings.gif at 0 bytes'."""
    path = tmp_path / "rings.gif"
    path.write_bytes(b"the old figure")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(path) as tmp:
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
    assert path.read_bytes() == b"the old figure" and os.listdir(tmp_path) == ["rings.gif"]


def test_a_killed_plot_keeps_the_old_figure(tmp_path, monkeypatch):
    """Scenario 'a killed `mdwrinkle plot` leaves rings.gif at 0 bytes'."""
    from mdwrinkle.plots import run as plots_run

    folder = tmp_path / "run"
    run_shrink(system_from_dict(TINY), folder)
    (folder / "plots").mkdir()
    (folder / "plots" / "rings.gif").write_bytes(b"GIF89a the old animation")

    def killed_midway(run_folder, out):
        Path(out).write_bytes(b"")  # what a writer leaves when it is killed
        raise KeyboardInterrupt

    monkeypatch.setattr(plots_run, "FIGURES", {"rings.gif": killed_midway})
    with pytest.raises(KeyboardInterrupt):
        plots_run.plot_run(folder)
    assert os.listdir(folder / "plots") == ["rings.gif"]
    assert (folder / "plots" / "rings.gif").read_bytes() == b"GIF89a the old animation"


def test_a_file_size_limit_ends_in_one_line_naming_the_file(tmp_path):
    """Scenario '`ulimit -f` gives a 25-line TypeError and leaves trajectory.dcd.tmp'."""
    import resource

    data = merged(TINY, protocol={"trajectory_every": 1, "checkpoint_every": 40,
                                  "max_strain": 0.04})
    path = system_file(tmp_path, data)
    folder = tmp_path / "run"
    limit = 12_000  # above every file of the start, below the DCD of 40 frames

    def limited():
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    done = subprocess.run([sys.executable, "-m", "mdwrinkle.cli", "run", str(path), "--out",
                           str(folder), "--quiet", "--no-plots"], capture_output=True, text=True,
                          preexec_fn=limited, timeout=120)
    assert done.returncode == 1, done.stderr
    line = one_line(done.stderr)
    assert "File too large" in line and str(folder) in line, line
    assert not [p for p in folder.iterdir() if ".tmp" in p.name]
    assert (folder / "parameters.json").exists() and (folder / "observables.csv").exists()


def test_a_full_disk_midway_is_exit_1_naming_the_file(tmp_path, capsys, monkeypatch):
    """Scenario 'ENOSPC exits 2 (not 1) and names no file'."""
    import mdwrinkle.util.atomic_files as atomic_files

    real = atomic_files.os.replace

    def full_disk(src, dst):
        if Path(dst).name == "spectra.npz":
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(src, dst)

    monkeypatch.setattr(atomic_files.os, "replace", full_disk)
    folder = tmp_path / "run"
    status, _, err = run_cli(["run", system_file(tmp_path, TINY), "--out", folder, "--quiet",
                              "--no-plots"], capsys)
    assert status == 1
    assert f"{folder / 'spectra.npz'}: No space left on device" in one_line(err)
    assert not [p for p in folder.iterdir() if ".tmp" in p.name]


def test_a_folder_that_cannot_be_made_is_exit_2_before_work(tmp_path, capsys, monkeypatch):
    """EACCES before any work: exit 2, one line naming the folder (permissions are
    simulated: as root they are not enforced)."""
    folder = tmp_path / "forbidden"
    real_mkdir = Path.mkdir

    def no_permission(self, *args, **kwargs):
        if self == folder:
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(self))
        return real_mkdir(self, *args, **kwargs)

    monkeypatch.setattr(Path, "mkdir", no_permission)
    status, _, err = run_cli(["run", system_file(tmp_path, TINY), "--out", folder, "--quiet",
                              "--no-plots"], capsys)
    line = one_line(err)
    assert status == 2 and str(folder) in line and "Permission denied" in line, line


def test_a_non_ascii_folder_works_dcd_included(tmp_path, capsys):
    """Scenario 'a non-ASCII --out (résumé) crashes at the first checkpoint'."""
    folder = tmp_path / "résumé"
    system = system_from_dict(TINY)
    run = ShrinkRun(system, folder)
    run.run(max_steps=5)  # a checkpoint with frames, then a resume
    status, _, err = run_cli(["run", system_file(tmp_path, system.to_dict()), "--out", folder,
                              "--quiet", "--no-plots"], capsys)
    assert status == 0, err
    with dcd_file(folder / "trajectory.dcd", "r") as handle:
        frames = handle.read()[0]
    assert len(frames) == len(np.load(folder / "trajectory_strain.npy")) >= 4
    from mdwrinkle import load_run

    assert load_run(folder).trajectory.n_frames == len(frames)  # the Python API reads it too


# ---------------------------------------------------------------- tracebacks on accepted inputs
@pytest.mark.parametrize("table, key, value, words", [
    ("noise", "seed", 2**31 - 1, "<= 2147483646"),
    ("protocol", "max_iterations", 10**11, "<= 2147483647"),
    ("model", "R0", 1e308, "<= 1e+08"),
    ("protocol", "delta", -1e-3, "0 <= value < 1"),
])
def test_values_beyond_what_openmm_or_a_step_count_takes_are_refused(tmp_path, capsys, table, key,
                                                                    value, words):
    """Scenarios 'seed = 2147483647', 'max_iterations = 1e11', 'R0 = 1e308 blames R1'."""
    path = system_file(tmp_path, merged(TINY, **{table: {key: value}}))
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    line = one_line(err)
    assert status == 2 and f"{table}.{key}: got" in line and words in line, line


def test_the_largest_seed_runs(tmp_path):
    system = system_from_dict(merged(FINITE, noise={"seed": 2**31 - 2}))
    assert run_shrink(system, tmp_path / "run")["status"] == "completed"


def test_a_rate_that_needs_too_many_steps_is_refused(tmp_path, capsys):
    """Scenario 'rate = 1e-300' (explicit Euler: too many time steps)."""
    path = system_file(tmp_path, merged(FINITE, protocol={"rate": 1e-300}))
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    assert status == 2 and "protocol.rate: got 1e-300" in one_line(err)


def test_a_vanishing_rate_with_the_implicit_scheme_is_refused(tmp_path, capsys):
    """Scenario 'rate = 1e-300' (implicit Euler: an automatic step of 1e297 time units,
    where round-off makes I + dt H indefinite)."""
    path = system_file(tmp_path, merged(FINITE, protocol={"rate": 1e-300, "scheme": "implicit"}))
    status, _, err = run_cli(["run", path, "--out", tmp_path / "run", "--quiet", "--no-plots"], capsys)
    assert status == 2 and "protocol.rate: got 1e-300" in one_line(err) and "round-off" in err
    system = system_from_dict(merged(FINITE, protocol={"rate": 1e-3, "scheme": "implicit"}))
    assert run_shrink(system, tmp_path / "slow")["status"] == "completed"  # slow, not vanishing


def test_the_rigid_drift_of_a_long_hot_run_is_warned_about():
    slow = system_from_dict(merged(FINITE, protocol={"rate": 1e-12}, noise={"temperature": 1e-3}))
    assert any("drifts by about" in w for w in system_warnings(slow))


@pytest.mark.parametrize("build, key", [
    (lambda: ModelParameters(N=3), "model.N"),
    (lambda: ProtocolParameters(delta=-1e-3), "protocol.delta"),
    (lambda: NoiseParameters(seed=2**31), "noise.seed"),
    (lambda: EventParameters(mode_gap=1.5), "events.mode_gap"),
    (lambda: ModelParameters(R0="15"), "model.R0"),
    (lambda: SystemParameters(model={"N": 16}), "model"),
])
def test_dataclasses_built_directly_are_validated(build, key):
    """Scenario 'ModelParameters(N=3) built directly in Python (no validation)'."""
    with pytest.raises(ParameterError) as info:
        build()
    assert str(info.value).startswith(key)


def test_max_iterations_as_a_float_is_refused():
    with pytest.raises(ParameterError, match="protocol.max_iterations: expected int"):
        ProtocolParameters(max_iterations=1e11)


def test_dataclasses_built_directly_store_typed_values():
    model = ModelParameters(N=np.int64(16), R0=3)
    assert type(model.N) is int and type(model.R0) is float


def test_a_utf8_bom_is_accepted(tmp_path):
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + toml(TINY).encode())
    assert load_system(path).model.N == 16


def test_a_utf16_system_file_and_metrology_csv_are_named(tmp_path, capsys):
    """Scenario 'a UTF-16 metrology CSV' (traceback)."""
    csv = tmp_path / "data.csv"
    csv.write_text("R,h,wavelength\n1,2,3\n", encoding="utf-16")
    status, _, err = run_cli(["metrology", csv], capsys)
    assert status == 2 and "UTF-16" in one_line(err) and str(csv) in err
    path = tmp_path / "system.toml"
    path.write_text(toml(TINY), encoding="utf-16")
    with pytest.raises(ParameterError, match="encoded as UTF-16"):
        load_system(path)


def test_plot_of_a_header_only_observables_file_is_one_line(tmp_path, capsys):
    folder = tmp_path / "run"
    run_shrink(system_from_dict(TINY), folder)
    observables = folder / "observables.csv"
    observables.write_text("".join(observables.read_text().splitlines(keepends=True)[:2]))
    status, _, err = run_cli(["plot", folder], capsys)
    assert status == 2 and "holds no rows" in one_line(err)


def test_a_sweep_checks_every_point_before_it_starts_any(tmp_path, capsys):
    """Scenario '`sweep` with a bad platform fails after work starts'."""
    path = system_file(tmp_path, TINY)
    out = tmp_path / "sweep"
    status, _, err = run_cli(["sweep", path, "--set", "protocol.platform=Reference,Nowhere",
                              "--out", out, "--workers", "1"], capsys)
    assert status == 2 and "point 1" in one_line(err) and "Nowhere" in err
    assert not out.exists() or not any(out.iterdir())


# ---------------------------------------------------------------- signals
def test_sigterm_checkpoints_and_exits_143_and_the_rerun_resumes(tmp_path):
    """Scenario 'SIGTERM is silent'."""
    data = merged(TINY, protocol={"delta": 2e-4, "max_strain": 0.06, "checkpoint_every": 20})
    path = system_file(tmp_path, data)
    folder = tmp_path / "run"
    command = [sys.executable, "-m", "mdwrinkle.cli", "run", str(path), "--out", str(folder),
               "--quiet", "--no-plots"]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (folder / "checkpoint.npz").exists() and time.time() < deadline:
        time.sleep(0.02)
    process.send_signal(signal.SIGTERM)
    err = process.communicate(timeout=60)[1]
    if process.returncode == 0:
        pytest.skip("the run finished before SIGTERM arrived")
    assert process.returncode == 143, err
    assert one_line(err).startswith("mdwrinkle run: terminated (SIGTERM) at step")
    summary = RunSummary.read(folder)
    assert summary.status == "running" and not summary.finished
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert RunSummary.read(folder).finished


def test_ctrl_c_checkpoints_at_the_end_of_the_step_and_the_resume_is_identical(tmp_path):
    """Ctrl-C (as SIGTERM) ends the step under way, writes a checkpoint and stops; the
    rerun ends with the bytes of an uninterrupted run."""
    from mdwrinkle.errors import Interrupted

    system = system_from_dict(TINY)
    folder = tmp_path / "interrupted"
    run = ShrinkRun(system, folder)

    def press_ctrl_c(step):
        if step == 3:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(Interrupted) as info:
        run.run(on_step=press_ctrl_c)
    assert info.value.signum == signal.SIGINT and "at step 3" in str(info.value)
    with np.load(folder / "checkpoint.npz") as data:
        assert json.loads(str(data["meta"]))["step"] == 3  # not a periodic one (every 4)
    assert RunSummary.read(folder).status == "running"
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handlers restored
    run_shrink(system, folder)
    run_shrink(system, tmp_path / "whole")
    for name in ("observables.csv", "trajectory.dcd", "spectra.npz", "final_state.npz"):
        assert (folder / name).read_bytes() == (tmp_path / "whole" / name).read_bytes(), name


def test_a_second_signal_stops_at_once(tmp_path):
    from mdwrinkle.errors import Interrupted

    run = ShrinkRun(system_from_dict(TINY), tmp_path / "run")

    def terminate_twice(step):
        if step == 5:
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGTERM)

    with pytest.raises(Interrupted, match="again: stopped at once") as info:
        run.run(on_step=terminate_twice)
    assert info.value.signum == signal.SIGTERM
    with np.load(tmp_path / "run" / "checkpoint.npz") as data:
        assert json.loads(str(data["meta"]))["step"] == 4  # the last periodic checkpoint stands

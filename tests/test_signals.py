"""A run that gets a signal (SIGTERM, Ctrl-C, a second signal): a checkpoint at the end of
the step under way, one line and exit 143 (130), and a rerun that resumes to the bytes of
an uninterrupted run."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from helpers.scenarios import TINY, merged, one_line, system_file
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.runner.shrink_run import ShrinkRun, run_shrink
from mdwrinkle.runner.summary import RunSummary
from helpers.timeouts import SAFETY_NET_S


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
    done = subprocess.run(command, capture_output=True, text=True, timeout=SAFETY_NET_S)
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

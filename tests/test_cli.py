"""The command line's one place for errors (mdwrinkle.cli.main): one line, one exit status.

=========================  ======
raised                     status
=========================  ======
ParameterError             2
OSError                    2 (the message names the path)
RunFailure, MdwrinkleError 1
KeyboardInterrupt          130
=========================  ======
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from mdwrinkle import cli
from mdwrinkle.errors import MdwrinkleError, RunFailure
from helpers.timeouts import SAFETY_NET_S

ROOT = Path(__file__).resolve().parent.parent


def one_line(err: str, command: str) -> str:
    """The single stderr line of a handled error (asserts there is exactly one)."""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"mdwrinkle {command}: "), err
    assert "Traceback" not in err
    return lines[0]


def test_parameter_error_exits_2(tmp_path, capsys):
    assert cli.main(["stability", str(tmp_path / "missing.toml")]) == 2
    assert "no such system file" in one_line(capsys.readouterr().err, "stability")


@pytest.mark.parametrize("error, status", [(RunFailure("chains crossed at step 7"), 1),
                                           (MdwrinkleError("line fit did not converge"), 1)])
def test_run_failure_exits_1(monkeypatch, capsys, error, status):
    import mdwrinkle.cli.stability as command

    def fail(args):
        raise error

    monkeypatch.setattr(command, "run_cli", fail)  # add_cli binds it when main builds the parser
    assert cli.main(["stability"]) == status
    assert one_line(capsys.readouterr().err, "stability").endswith(f"error: {error}")


def test_os_error_exits_2_naming_the_path(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder\n")
    target = blocker / "sub" / "data.csv"
    assert cli.main(["metrology", str(target), "--synthetic", "5"]) == 2
    line = one_line(capsys.readouterr().err, "metrology")
    assert str(blocker / "sub") in line and os.strerror(errno.ENOTDIR) in line


def test_unwritable_folder_exits_2(tmp_path, capsys):
    folder = tmp_path / "read_only"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        if os.access(folder, os.W_OK):
            pytest.skip("running as root: permissions do not stop writing")
        assert cli.main(["metrology", str(folder / "d.csv"), "--synthetic", "5"]) == 2
        line = one_line(capsys.readouterr().err, "metrology")
        assert str(folder / "d.csv") in line and os.strerror(errno.EACCES) in line
    finally:
        folder.chmod(0o700)


def test_traceback_on_request(tmp_path, monkeypatch):
    monkeypatch.setenv("MDWRINKLE_TRACEBACK", "1")
    from mdwrinkle.errors import ParameterError

    with pytest.raises(ParameterError, match="no such system file"):
        cli.main(["stability", str(tmp_path / "missing.toml")])


@pytest.mark.parametrize("signum, status, words", [
    (signal.SIGINT, 130, "interrupted (Ctrl-C)"),
    (signal.SIGTERM, 143, "terminated (SIGTERM)"),  # handled as Ctrl-C is
])
def test_ctrl_c_exits_130_with_one_line(tmp_path, signum, status, words):
    """SIGINT (or SIGTERM) while the command waits on its input: one line, status 130 (143).

    The input is a FIFO: once the command has opened it (our non-blocking
    open for writing succeeds only then), it is blocked reading inside the
    command, past every import, and SIGINT lands there.
    """
    fifo = tmp_path / "data.csv"
    os.mkfifo(fifo)
    proc = subprocess.Popen([sys.executable, "-m", "mdwrinkle.cli", "metrology", str(fifo)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    writer = None
    try:
        deadline = time.monotonic() + 60
        while writer is None:
            try:
                writer = os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)
            except OSError as exc:  # ENXIO: no reader yet
                assert exc.errno == errno.ENXIO
                assert proc.poll() is None, proc.communicate()
                assert time.monotonic() < deadline, "the command never opened its input"
                time.sleep(0.05)
        time.sleep(0.2)  # the reader now blocks in read()
        proc.send_signal(signum)
        out, err = proc.communicate(timeout=30)
    finally:
        if writer is not None:
            os.close(writer)
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == status, err
    assert one_line(err, "metrology") == f"mdwrinkle metrology: {words}"
    assert out == ""


def test_python_m_entry_point_and_no_command(capsys):
    done = subprocess.run([sys.executable, "-m", "mdwrinkle.cli", "--version"],
                          capture_output=True, text=True, timeout=SAFETY_NET_S)
    assert done.returncode == 0 and done.stdout.startswith("mdwrinkle ")
    from mdwrinkle import __version__
    from mdwrinkle.version import git_commit

    assert done.stdout.split()[1] == __version__ != "0.1.0"
    commit = git_commit()  # in a checkout (CI's clone): the commit is named
    assert commit is None or f"(git {commit['commit'][:12]}" in done.stdout
    assert cli.main([]) == 2


def test_every_subcommand_is_listed():
    text = cli.build_parser().format_help()
    for command in ("run", "stability", "metrology", "sweep"):
        assert command in text


# ------------------------------------------------ a path that is a folder or a file: one line
@pytest.mark.parametrize("command", ["run", "stability", "sweep"])
def test_system_path_that_is_a_folder(tmp_path, capsys, command):
    argv = [command, str(tmp_path)]
    if command == "sweep":
        argv += ["--set", "model.J=1", "--out", str(tmp_path / "sw")]
    if command == "run":
        argv += ["--out", str(tmp_path / "run")]
    assert cli.main(argv) == 2
    line = one_line(capsys.readouterr().err, command)
    assert f"{tmp_path}: is a folder" in line


def test_sweep_out_that_is_a_file(tmp_path, capsys):
    system = tmp_path / "s.toml"
    system.write_text("")
    out = tmp_path / "out.txt"
    out.write_text("a file\n")
    assert cli.main(["sweep", str(system), "--set", "model.J=1", "--out", str(out)]) == 2
    assert f"--out {out}: is a file" in one_line(capsys.readouterr().err, "sweep")
    assert out.read_text() == "a file\n"


def test_sweep_out_that_cannot_be_written(tmp_path, capsys):
    system = tmp_path / "s.toml"
    system.write_text("")
    blocker = tmp_path / "a_file"
    blocker.write_text("")
    assert cli.main(["sweep", str(system), "--set", "model.J=1", "--out", str(blocker / "sw")]) == 2
    line = one_line(capsys.readouterr().err, "sweep")
    assert f"--out {blocker / 'sw'}: cannot write there" in line

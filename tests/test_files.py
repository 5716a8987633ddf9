"""What a run writes and how (mdwrinkle.runner.files, mdwrinkle.util.atomic_files): every
column, key and array documented in docs/outputs.md, DCDs read quietly, and writes that
fail (a killed writer, a full disk, a file size limit, a folder that cannot be made)
keep what was there and end in one line naming the file."""

import errno
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from helpers.scenarios import TINY, merged, one_line, run_cli, system_file
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.runner.files import OBSERVABLE_COLUMNS, OBSERVABLE_UNITS, atomic_path, dcd_file
from mdwrinkle.runner.shrink_run import ShrinkRun
from mdwrinkle.runner.summary import schema
from helpers.timeouts import SAFETY_NET_S

ROOT = Path(__file__).resolve().parent.parent
OUTPUTS_DOC = (ROOT / "docs" / "outputs.md").read_text()


def test_outputs_doc_lists_every_column_key_and_array(tiny_run):
    for column in OBSERVABLE_COLUMNS:  # the doc's row states the unit the code states
        row = re.search(rf"^\| `{column}` \| .* \| (\S+) \|$", OUTPUTS_DOC, re.M)
        assert row and row.group(1) == OBSERVABLE_UNITS[column], column
    assert set(OBSERVABLE_UNITS) == set(OBSERVABLE_COLUMNS)
    second = (tiny_run / "observables.csv").read_text().splitlines()[1]
    assert second.startswith("# step: ") and "a2: rest length of the inner springs [L]" in second
    for key in schema()["properties"]:
        assert f"| `{key}` |" in OUTPUTS_DOC, key
    for name in ("spectra.npz", "final_state.npz"):
        with np.load(tiny_run / name) as data:
            for array in data.files:
                generic = re.sub(r"^(first_generation|second_generation|breakdown)_", "<event>_",
                                 array)
                assert f"| `{array}` |" in OUTPUTS_DOC or f"| `{generic}` |" in OUTPUTS_DOC, array
    data = json.loads((tiny_run / "summary.json").read_text())
    for key in data["versions"]:
        assert f"`{key}`" in OUTPUTS_DOC, key
    for record in data["events"].values():
        for key in record:
            assert f"`{key}`" in OUTPUTS_DOC, key


def test_reading_a_dcd_prints_nothing(tmp_path, capfd):
    """mdtraj's DCD plugin prints two lines from C on every open for reading; a command's
    output (``mdwrinkle plot``, ``load_run``) must not carry them."""
    import numpy as np

    from mdwrinkle.runner.files import dcd_file

    path = tmp_path / "t.dcd"
    with dcd_file(path, "w") as handle:
        handle.write(np.zeros((2, 4, 3), dtype=np.float32))
    capfd.readouterr()
    with dcd_file(path, "r") as handle:
        frames = handle.read()[0]
    print("after")
    out, err = capfd.readouterr()
    assert frames.shape == (2, 4, 3)
    assert "dcdplugin" not in out + err and out == "after\n"


def test_a_failed_write_keeps_the_old_file_and_leaves_no_temporary(tmp_path):
    """Scenario 'a killed plot leaves rings.gif at 0 bytes'."""
    path = tmp_path / "rings.gif"
    path.write_bytes(b"the old figure")
    with pytest.raises(KeyboardInterrupt):
        with atomic_path(path) as tmp:
            tmp.write_bytes(b"half")
            raise KeyboardInterrupt
    assert path.read_bytes() == b"the old figure" and os.listdir(tmp_path) == ["rings.gif"]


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
                          preexec_fn=limited, timeout=SAFETY_NET_S)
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

"""Tests of mdwrinkle.sweep: the table, the restart, validation, the Dask path."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from helpers.scenarios import TINY as TINY_SCENARIO, one_line, run_cli, system_file
from mdwrinkle import sweep
from mdwrinkle.config.overrides import parse_assignment
from mdwrinkle.cli import main
from mdwrinkle.errors import ParameterError
from mdwrinkle.config.schema import system_from_dict

#: N = 24, soft rungs, literal bending: the zigzag goes unstable at s_c = 0.0152
#: (linear stability), so a shrink to 0.025 records a first generation in ~1 s.
TINY = {
    "model": {"N": 24, "R0": 3.0, "a3": 0.3, "J": 0.01, "V1": 50.0, "V2": 2.0, "V3": 1.0,
              "bending": "neighbor"},
    "protocol": {"delta": 1e-3, "max_strain": 0.025, "platform": "Reference", "report_every": 5,
                 "trajectory_every": 5, "checkpoint_every": 10},
}

TINY_TOML = """
[model]
N = 24
R0 = 3.0
a3 = 0.3
J = 0.01
V1 = 50.0
V2 = 2.0
V3 = 1.0
bending = "neighbor"

[protocol]
kind = "quasistatic"
delta = 1e-3
max_strain = 0.025
platform = "Reference"
report_every = 5
trajectory_every = 5
checkpoint_every = 10
"""


@pytest.fixture
def base():
    return system_from_dict(TINY)


def test_grid_and_names():
    points = sweep.grid({"model.J": [0.01, 0.1], "protocol.delta": [1e-3, 2e-3]})
    assert points == [{"model.J": 0.01, "protocol.delta": 1e-3}, {"model.J": 0.01, "protocol.delta": 2e-3},
                      {"model.J": 0.1, "protocol.delta": 1e-3}, {"model.J": 0.1, "protocol.delta": 2e-3}]
    assert sweep.point_name({"model.J": 0.01, "model.bending": "bond"}) == "model.J_0.01__model.bending_bond"
    assert parse_assignment("model.N=24,48") == ("model.N", [24, 48])
    assert parse_assignment("model.bending=bond,neighbor") == ("model.bending", ["bond", "neighbor"])
    assert parse_assignment("protocol.stop_at_breakdown=false")[1] == [False]


def test_sweep_table_and_restart(base, tmp_path):
    points = sweep.grid({"model.J": [0.01, 0.1]})
    rows = sweep.run_sweep(base, points, tmp_path, workers=1)
    assert [r["point"] for r in rows] == points
    for row in rows:
        assert row["status"] == "completed" and row["finished"] is True and not row["reused"]
        assert row["first_strain"] == pytest.approx(0.016, abs=2.5e-3)  # linear: 0.0152
        assert row["linear_onset_strain"] == pytest.approx(0.01522, abs=1e-4)
        assert row["linear_mode"] == 12 and row["first_growing_mode"] is not None
        assert row["wall_seconds"] > 0
    table = sweep.read_table(tmp_path / "sweep.csv")
    assert [t["model.J"] for t in table] == [0.01, 0.1]
    assert set(sweep.COLUMNS) <= set(table[0])
    assert table[0]["first_mode"] == rows[0]["first_mode"]
    assert table[0]["status"] == "completed"
    # point folders need no quoting (no "="), and no lock file is left behind
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == ["model.J_0.01",
                                                                        "model.J_0.1"]
    assert not list(tmp_path.rglob("*.lock"))  # neither the points' nor their runs'

    # restart: the finished points are reused, their files untouched; a new point runs
    summaries = [tmp_path / sweep.point_name(p) / "summary.json" for p in points]
    mtimes = [s.stat().st_mtime_ns for s in summaries]
    time.sleep(0.05)
    more = sweep.run_sweep(base, points + [{"model.J": 1.0}], tmp_path, workers=1)
    assert [r["reused"] for r in more] == [True, True, False]
    assert [s.stat().st_mtime_ns for s in summaries] == mtimes
    assert more[0]["wall_seconds"] == pytest.approx(rows[0]["wall_seconds"])
    assert more[0]["first_strain"] == rows[0]["first_strain"]
    assert len(sweep.read_table(tmp_path / "sweep.csv")) == 3


def test_unfinished_point_resumes(base, tmp_path):
    from mdwrinkle.runner.shrink_run import run_shrink

    system = sweep.point_system(base, {"model.J": 0.01})
    folder = tmp_path / sweep.point_name({"model.J": 0.01})
    run_shrink(system, folder, max_steps=7)  # interrupted
    assert sweep.finished_summary(folder, system) is None
    rows = sweep.run_sweep(base, [{"model.J": 0.01}], tmp_path, workers=1)
    assert rows[0]["finished"] is True and rows[0]["steps"] == 25 and not rows[0]["reused"]


#: Row columns that depend on where and when a point ran, not on its result.
CIRCUMSTANCES = ("wall_seconds", "folder", "reused")


def test_parallel_pool(base, tmp_path):
    """The pool's results are the serial run's, to the bit (Reference platform, same seeds)."""
    points = sweep.grid({"model.J": [0.01, 0.1]})
    rows = sweep.run_sweep(base, points, tmp_path / "pool", workers=2)
    serial = sweep.run_sweep(base, points, tmp_path / "serial", workers=1)
    assert [r["status"] for r in rows] == ["completed", "completed"]
    same = [c for c in sweep.COLUMNS if c not in CIRCUMSTANCES]
    for pooled, alone in zip(rows, serial):
        assert pooled["point"] == alone["point"]
        assert {c: pooled[c] for c in same} == {c: alone[c] for c in same}
        assert pooled["first_strain"] is not None and pooled["steps"] == 25
        a, b = Path(pooled["folder"]), Path(alone["folder"])
        assert json.loads((a / "summary.json").read_text())["events"] == \
            json.loads((b / "summary.json").read_text())["events"]
        with np.load(a / "final_state.npz") as x, np.load(b / "final_state.npz") as y:
            assert x.files == y.files
            for name in x.files:
                assert np.array_equal(x[name], y[name]), name
    assert sweep.read_table(tmp_path / "pool" / "sweep.csv") == [
        {**row, "folder": row["folder"].replace("serial", "pool"),
         "wall_seconds": pooled_row["wall_seconds"]}
        for row, pooled_row in zip(sweep.read_table(tmp_path / "serial" / "sweep.csv"),
                                   sweep.read_table(tmp_path / "pool" / "sweep.csv"))
    ]


@pytest.mark.parametrize("point, words", [
    ({"model.Jx": 1.0}, "model.Jx"),
    ({"J": 1.0}, "dotted key"),
    ({"modle.J": 1.0}, "modle"),
    ({"model.J": -1.0}, "model.J"),
    ({"model.N": 2.5}, "model.N"),
    ({"model.bending": "curly"}, "model.bending"),
])
def test_bad_points_raise_before_any_work(base, tmp_path, point, words):
    good = {k: 0.01 if k == "model.J" else v for k, v in point.items()}
    with pytest.raises(ParameterError, match=words.replace(".", r"\.")):
        sweep.run_sweep(base, [{"model.J": 0.01}, point], tmp_path / "out", workers=1)
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    del good


def test_cli(tmp_path, capsys):
    system = tmp_path / "tiny.toml"
    system.write_text(TINY_TOML)
    out = tmp_path / "sw"
    assert main(["sweep", str(system), "--set", "model.J=0.01,0.1", "--out", str(out),
                 "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "2 point(s)" in text and "sweep.csv" in text
    assert "figure: " in text and (out / "sweep.png").stat().st_size > 0  # the table drawn
    assert len(sweep.read_table(out / "sweep.csv")) == 2
    assert main(["sweep", str(system), "--set", "model.J=0.01,0.1", "--out", str(out)]) == 0
    assert text.count("reused") == 0 and capsys.readouterr().out.count("(reused)") == 2
    # errors: exit status 2 and a message naming the key, nothing run
    assert main(["sweep", str(system), "--set", "model.V9=1", "--out", str(tmp_path / "bad")]) == 2
    assert "model.V9" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
    assert main(["sweep", str(system), "--set", "model.J", "--out", str(tmp_path / "bad")]) == 2
    assert main(["sweep", str(system), "--set", "model.J=1", "--set", "model.J=2",
                 "--out", str(tmp_path / "bad")]) == 2
    assert "twice" in capsys.readouterr().err


def test_dask_local_cluster(base, tmp_path):
    distributed = pytest.importorskip("distributed")
    started = time.perf_counter()
    try:
        cluster = distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                                           dashboard_address=None)
    except Exception as exc:  # pragma: no cover - environment-dependent
        pytest.skip(f"no LocalCluster here: {exc}")
    try:
        with distributed.Client(cluster) as client:
            rows = sweep.run_sweep(base, sweep.grid({"model.J": [0.01, 0.1]}), tmp_path,
                                   scheduler=client)
            assert [r["status"] for r in rows] == ["completed", "completed"]
            assert rows[0]["first_strain"] is not None
            # by address too
            again = sweep.run_sweep(base, [{"model.J": 0.01}, {"model.J": 0.2}], tmp_path,
                                    scheduler=cluster.scheduler_address)
            assert [r["reused"] for r in again] == [True, False]
    finally:
        cluster.close()
    assert time.perf_counter() - started < 60


def test_missing_dask_message(base, tmp_path, monkeypatch):
    import builtins

    real_import = builtins.__import__

    def fake_import(name, *args, **kwargs):
        if name.startswith("distributed"):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", fake_import)
    with pytest.raises(Exception, match="Dask distributed"):
        sweep.run_sweep(base, [{"model.J": 0.01}], tmp_path, scheduler="tcp://127.0.0.1:1")


# ------------------------------------------------------------ one writer per point
def test_set_refuses_an_empty_value():
    for text in ("model.J=1,,2", "model.J=1,", "model.J=,1"):
        with pytest.raises(ParameterError, match="is empty"):
            parse_assignment(text)


def test_numpy_values_give_plain_names():
    point = {"model.J": np.float64(0.01), "model.N": np.int64(24)}
    assert sweep.point_name(point) == "model.J_0.01__model.N_24"


def test_a_held_point_is_not_touched(base, tmp_path, capsys):
    point = {"model.J": 0.01}
    folder = tmp_path / sweep.point_name(point)
    with sweep.point_lock(folder):
        assert sweep.lock_holder(folder)["pid"] == os.getpid()
        rows = sweep.run_sweep(base, [point], tmp_path, workers=1)
        assert rows[0]["status"] == sweep.LOCKED and rows[0]["finished"] is False
        assert f"PID {os.getpid()}" in rows[0]["message"]
        assert [p.name for p in folder.iterdir()] == [sweep.LOCK_FILE]  # nothing written
        system = tmp_path / "tiny.toml"
        system.write_text(TINY_TOML)
        assert main(["sweep", str(system), "--set", "model.J=0.01", "--out", str(tmp_path),
                     "--workers", "1"]) == 1
        assert "being run by PID" in capsys.readouterr().out
    assert sweep.lock_holder(folder) == {}
    rows = sweep.run_sweep(base, [point], tmp_path, workers=1)
    assert rows[0]["status"] == "completed"


HOLD_LOCK = """
import sys, time
from mdwrinkle import sweep
with sweep.point_lock(sys.argv[1]):
    print("held", flush=True)
    time.sleep(600)
"""


def test_a_killed_writer_leaves_the_point_free(tmp_path):
    folder = tmp_path / "point"
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, str(folder)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(sweep.PointLocked, match=f"PID {holder.pid}"):
            with sweep.point_lock(folder):
                pass
    finally:
        holder.kill()
        holder.wait(timeout=30)
    with sweep.point_lock(folder):  # the kernel released the dead holder's lock
        assert sweep.lock_holder(folder)["pid"] == os.getpid()


# ------------------------------------------------------------ no orphan workers
psutil = pytest.importorskip("psutil")

BUSY_POOL = """
import time
from mdwrinkle import sweep
pool = sweep.local_pool(2)
futures = [pool.submit(time.sleep, 600) for _ in range(3)]
print("submitted", flush=True)
time.sleep(600)
"""


def workers_of(parent: "psutil.Process", count: int, timeout: float = 60.0) -> list:
    """The spawned worker processes of ``parent`` once ``count`` of them run."""
    deadline = time.monotonic() + timeout
    while True:
        found = [p for p in parent.children(recursive=True)
                 if "spawn_main" in " ".join(p.cmdline())]
        if len(found) >= count:
            return found
        assert time.monotonic() < deadline, "the workers never started"
        time.sleep(0.1)


def assert_all_gone(processes, timeout: float = 10.0) -> None:
    gone, alive = psutil.wait_procs(processes, timeout=timeout)
    for p in alive:
        p.kill()
    assert not alive, f"{len(alive)} worker(s) outlived their parent"


def test_busy_workers_die_with_a_killed_parent():
    proc = subprocess.Popen([sys.executable, "-c", BUSY_POOL], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline() == "submitted\n"
        workers = workers_of(psutil.Process(proc.pid), 2)
        time.sleep(1.0)  # the initializers have run: the workers sleep in their tasks
    finally:
        proc.kill()  # SIGKILL: no cleanup in the parent
        proc.wait(timeout=30)
    assert_all_gone(workers)


LONG = TINY_TOML.replace("delta = 1e-3", "delta = 1e-5").replace("max_strain = 0.025",
                                                                 "max_strain = 0.2")


def start_long_sweep(tmp_path):
    system = tmp_path / "long.toml"
    system.write_text(LONG)
    out = tmp_path / "sw"
    proc = subprocess.Popen([sys.executable, "-m", "mdwrinkle.cli", "sweep", str(system), "--set",
                             "model.J=0.01,0.02,0.03", "--out", str(out), "--workers", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, out


def busy_points(out: Path, count: int, timeout: float = 90.0) -> dict:
    """``{folder: holder pid}`` once ``count`` points are held (their lock files name a PID)."""
    deadline = time.monotonic() + timeout
    while True:
        held = {p.parent: sweep.lock_holder(p.parent).get("pid") for p in out.glob(f"*/{sweep.LOCK_FILE}")}
        held = {k: v for k, v in held.items() if v}
        if len(held) >= count:
            return held
        assert time.monotonic() < deadline, "the points never started"
        time.sleep(0.1)


def test_sigkill_of_a_parallel_sweep_leaves_no_process(tmp_path):
    proc, out = start_long_sweep(tmp_path)
    try:
        held = busy_points(out, 2)
        workers = workers_of(psutil.Process(proc.pid), 2)
        assert set(held.values()) <= {w.pid for w in workers}  # the lock names the writer
    finally:
        proc.kill()
        proc.wait(timeout=30)
    assert_all_gone(workers)
    # the dead writers' locks are free: a restart could take every point at once
    for folder in held:
        with sweep.point_lock(folder):
            pass


def test_ctrl_c_of_a_parallel_sweep_stops_its_workers(tmp_path):
    proc, out = start_long_sweep(tmp_path)
    try:
        busy_points(out, 2)
        workers = workers_of(psutil.Process(proc.pid), 2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert err.strip() == "mdwrinkle sweep: interrupted (Ctrl-C)"
    assert_all_gone(workers, timeout=5.0)


def test_a_sweep_checks_every_point_before_it_starts_any(tmp_path, capsys):
    """Scenario '`sweep` with a bad platform fails after work starts'."""
    path = system_file(tmp_path, TINY_SCENARIO)
    out = tmp_path / "sweep"
    status, _, err = run_cli(["sweep", path, "--set", "protocol.platform=Reference,Nowhere",
                              "--out", out, "--workers", "1"], capsys)
    assert status == 2 and "point 1" in one_line(err) and "Nowhere" in err
    assert not out.exists() or not any(out.iterdir())

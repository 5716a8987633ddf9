"""Tests of mdwrinkle.sweep: the table, the restart, validation, the Dask path."""

from __future__ import annotations

import time

import pytest

from mdwrinkle import sweep
from mdwrinkle.cli import main
from mdwrinkle.errors import ParameterError
from mdwrinkle.parameters import system_from_dict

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
    assert sweep.point_name({"model.J": 0.01, "model.bending": "bond"}) == "model.J=0.01__model.bending=bond"
    assert sweep.parse_assignment("model.N=24,48") == ("model.N", [24, 48])
    assert sweep.parse_assignment("model.bending=bond,neighbor") == ("model.bending", ["bond", "neighbor"])
    assert sweep.parse_assignment("protocol.stop_at_breakdown=false")[1] == [False]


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
    from mdwrinkle.protocol import run_shrink

    system = sweep.point_system(base, {"model.J": 0.01})
    folder = tmp_path / sweep.point_name({"model.J": 0.01})
    run_shrink(system, folder, max_steps=7)  # interrupted
    assert sweep.finished_summary(folder, system) is None
    rows = sweep.run_sweep(base, [{"model.J": 0.01}], tmp_path, workers=1)
    assert rows[0]["finished"] is True and rows[0]["steps"] == 25 and not rows[0]["reused"]


def test_parallel_pool(base, tmp_path):
    rows = sweep.run_sweep(base, sweep.grid({"model.J": [0.01, 0.1]}), tmp_path, workers=2)
    assert [r["status"] for r in rows] == ["completed", "completed"]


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

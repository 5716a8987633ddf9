"""One command-line grammar: every command takes an optional system file (the packaged
default without one), --set and the shortcuts --max-strain and --platform; lists are
space-separated; the default run folder names every override; a finished run's rerun
says so."""

import json

import pytest

from mdwrinkle.cli import main

SMALL = ["--set", "model.N=24", "--set", "model.R0=2.5"]


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_the_run_folder_names_the_shortcuts_and_plot_finds_the_run(in_tmp, capsys):
    assert main(["run", *SMALL, "--max-strain", "0.002", "--no-plots", "--quiet"]) == 0
    folder = in_tmp / "runs" / "default__protocol.max_strain_0.002__model.N_24__model.R0_2.5"
    summary = json.loads((folder / "summary.json").read_text())
    assert summary["parameters"]["protocol"]["max_strain"] == 0.002
    # a run at another max_strain goes to its own folder, not refused as "another system"
    assert main(["run", *SMALL, "--max-strain", "0.003", "--no-plots", "--quiet"]) == 0
    assert (in_tmp / "runs" / "default__protocol.max_strain_0.003__model.N_24__model.R0_2.5").is_dir()
    capsys.readouterr()
    assert main(["plot", *SMALL, "--max-strain", "0.002"]) == 0
    assert str((folder / "plots").relative_to(in_tmp)) in capsys.readouterr().out
    assert (folder / "plots" / "rings.png").stat().st_size > 0


def test_a_finished_run_rerun_says_already_complete(in_tmp, capsys):
    argv = ["run", *SMALL, "--max-strain", "0.002", "--no-plots", "--quiet", "--out", "r"]
    assert main(argv) == 0
    before = (in_tmp / "r" / "summary.json").read_bytes()
    capsys.readouterr()
    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "already complete" in out and "resum" not in out.split("already complete")[0]
    assert (in_tmp / "r" / "summary.json").read_bytes() == before


def test_show_and_stability_take_the_shortcuts(capsys):
    assert main(["show", "--max-strain", "0.3"]) == 0
    assert "\nmax_strain = 0.3\n" in capsys.readouterr().out
    assert main(["stability", "--json", "--max-strain", "0.05"]) == 0
    assert json.loads(capsys.readouterr().out) == {"onset_strain": None, "mode": None}


def test_sweep_without_a_system_file_and_with_space_separated_values(in_tmp, capsys):
    assert main(["sweep", *SMALL[:2], "--set", "model.J=0.01", "0.02", "--max-strain", "0.002",
                 "--out", "s", "--workers", "1", "--no-plot"]) == 0
    rows = (in_tmp / "s" / "sweep.csv").read_text().splitlines()
    assert len(rows) == 3  # a header and the two points
    points = sorted(p.name for p in (in_tmp / "s").iterdir() if p.is_dir())
    assert points == ["model.N_24__model.J_0.01", "model.N_24__model.J_0.02"]


def test_metrology_synthetic_writes_a_default_file(in_tmp, capsys):
    assert main(["metrology", "--synthetic", "8"]) == 0
    assert (in_tmp / "balloons_synthetic_8_seed0.csv").stat().st_size > 0
    assert "bending modulus" in capsys.readouterr().out
    assert main(["metrology"]) == 2
    assert "csv: give the measurements file" in capsys.readouterr().err


def test_show_writes_the_system_file_to_out(in_tmp, capsys):
    from mdwrinkle.config.schema import load_system

    assert main(["show", "--set", "model.J=0.05", "--max-strain", "0.3", "--out", "sub/j.toml"]) == 0
    assert "sub/j.toml" in capsys.readouterr().out
    system = load_system(in_tmp / "sub" / "j.toml")
    assert system.model.J == 0.05 and system.protocol.max_strain == 0.3


def test_stability_out_writes_its_json_and_figures(in_tmp, capsys):
    assert main(["stability", *SMALL, "--max-strain", "0.2", "--J-values", "0.01", "0.02",
                 "--out", "st"]) == 0
    written = json.loads((in_tmp / "st" / "stability.json").read_text())
    assert [row["J"] for row in written] == [0.01, 0.02]
    for name in ("dispersion.png", "onset_map.png"):
        assert (in_tmp / "st" / name).stat().st_size > 0
    assert "st/stability.json" in capsys.readouterr().out


def test_metrology_out_holds_the_synthetic_csv_the_report_and_the_figure(in_tmp, capsys):
    assert main(["metrology", "--synthetic", "8", "--out", "m"]) == 0
    for name in ("balloons_synthetic_8_seed0.csv", "metrology.txt", "metrology.png"):
        assert (in_tmp / "m" / name).stat().st_size > 0
    assert "bending modulus" in (in_tmp / "m" / "metrology.txt").read_text()


@pytest.mark.parametrize("command", ["run", "show", "stability", "branch", "sweep", "metrology"])
def test_every_command_takes_out(command, capsys):
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert "--out" in capsys.readouterr().out


def test_sweep_draws_each_points_figures(in_tmp, capsys):
    assert main(["sweep", *SMALL[:2], "--set", "model.J=0.01", "0.02", "--max-strain", "0.002",
                 "--out", "s", "--workers", "1"]) == 0
    assert "each point's figures" in capsys.readouterr().out
    for point in ("model.N_24__model.J_0.01", "model.N_24__model.J_0.02"):
        plots = in_tmp / "s" / point / "plots"
        assert (plots / "spectrogram.png").stat().st_size > 0 and (plots / "dispersion.png").is_file()
        assert not (plots / "rings.gif").exists()  # no animation per point
    assert (in_tmp / "s" / "sweep.png").stat().st_size > 0

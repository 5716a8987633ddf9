"""Configuration: one source of defaults, --set on every command, mdwrinkle show,
warnings for a run that cannot show wrinkles."""

import json
import sys

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from mdwrinkle.config import overrides as configuration
from mdwrinkle.cli import main
from mdwrinkle.errors import ParameterError
from mdwrinkle.config.schema import SECTIONS, SYSTEMS_DIR, default_system, load_system
from mdwrinkle.runner.checks import after_run_warnings
from mdwrinkle.runner.summary import RunSummary

#: A small, fast quasi-static system as --set options (linear onset s_c = 0.01522, n = 12).
TINY = ["model.N=24", "model.R0=3.0", "model.J=0.01", "model.bending=neighbor",
        "protocol.kind=quasistatic", "protocol.delta=1e-3", "protocol.report_every=5",
        "protocol.trajectory_every=5", "protocol.checkpoint_every=10"]


def sets(*texts):
    return [arg for text in texts for arg in ("--set", text)]


def test_show_prints_a_complete_system_that_loads_back(tmp_path, capsys):
    fig5 = str(SYSTEMS_DIR / "fig5.toml")
    cases = [([], default_system()),
             (sets("model.J=0.05"), default_system().replace(model={"J": 0.05})),
             ([fig5, *sets("protocol.kind=paper_cg", "noise.seed=7")],
              load_system(fig5).replace(protocol={"kind": "paper_cg"}, noise={"seed": 7}))]
    for argv, expected in cases:
        assert main(["show", *argv]) == 0
        text = capsys.readouterr().out
        path = tmp_path / "shown.toml"
        path.write_text(text)
        assert load_system(path) == expected, argv
        tables = tomllib.loads(text)
        assert set(tables) == set(SECTIONS)
        for section, values in tables.items():
            assert set(values) == set(expected.to_dict()[section]), section  # every key


def test_toml_values_round_trip_exactly():
    for value in (1e-5, 0.1 + 0.2, 1.6667e-16, 200, True, "bond", 'a "quoted" \\ name'):
        assert tomllib.loads(f"x = {configuration.toml_value(value)}")["x"] == value


def test_set_on_stability_is_the_default_system_with_that_key(tmp_path, capsys):
    """J = 0.05 on the default system gives s_c = 0.1998, n = 21 (the dataclass defaults'
    model would give 0.0780, n = 100), by --set and by a file."""
    assert main(["stability", "--json", *sets("model.J=0.05")]) == 0
    by_set = json.loads(capsys.readouterr().out)
    assert by_set["mode"] == 21 and by_set["onset_strain"] == pytest.approx(0.19976, abs=1e-5)
    path = tmp_path / "j.toml"
    path.write_text("[model]\nJ = 0.05\n")
    assert main(["stability", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == by_set
    # --set wins over the file and over --max-strain
    assert main(["stability", str(path), "--json", "--max-strain", "0.3",
                 *sets("protocol.max_strain=0.15")]) == 0
    assert json.loads(capsys.readouterr().out) == {"onset_strain": None, "mode": None}


@pytest.mark.parametrize("texts, words", [
    (["model.J"], "--set 'model.J': expected KEY=VALUE"),
    (["model.K=1"], "--set model.K: unknown key"),
    (["J=1"], "--set J: expected a dotted key"),
    (["model.J=1,2"], "--set 'model.J=1,2': 2 values; accepted: one value"),
    (["model.J=1", "model.J=2"], "--set model.J: given twice"),
    (["model.J=-1"], "--set model.J: got -1.0; accepted: a finite number >= 0"),
])
@pytest.mark.parametrize("command", ["run", "stability", "show"])
def test_set_errors_are_one_line_before_any_work(command, texts, words, tmp_path, capsys):
    out = tmp_path / "run"
    extra = ["--out", str(out)] if command == "run" else []
    assert main([command, *sets(*texts), *extra]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"mdwrinkle {command}: error: {words}" in err, err
    assert not out.exists()


def test_run_with_set_warns_when_no_onset_is_possible(tmp_path, capsys, monkeypatch):
    out = tmp_path / "run"
    argv = ["run", *sets(*TINY, "protocol.max_strain=0.01"), "--out", str(out), "--quiet",
            "--no-plots"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    warnings = [line for line in captured.err.splitlines() if "warning" in line]
    assert len(warnings) == 1 and warnings[0].startswith("mdwrinkle run: warning: the circular "
                                                         "state is linearly stable up to")
    summary = RunSummary.read(out)
    assert summary.warnings == [warnings[0].split("warning: ", 1)[1]]
    assert summary.parameters["model"]["N"] == 24 and summary.parameters["protocol"]["kind"] == \
        "quasistatic" and summary.parameters["protocol"]["max_strain"] == 0.01
    assert summary.plots == [] and "plots/" not in captured.out  # none drawn
    # a run that can wrinkle has no warning; without --out its folder names the --set keys
    monkeypatch.chdir(tmp_path)
    assert main(["run", *sets(*TINY[:2], "protocol.max_strain=0.025", *TINY[2:]), "--quiet",
                 "--no-plots"]) == 0
    assert "warning" not in capsys.readouterr().err
    folder = tmp_path / "runs" / ("default__model.N_24__model.R0_3__protocol.max_strain_0.025__"
                                  "model.J_0.01__model.bending_neighbor__protocol.kind_quasistatic"
                                  "__protocol.delta_0.001__protocol.report_every_5__protocol."
                                  "trajectory_every_5__protocol.checkpoint_every_10")
    assert RunSummary.read(folder).warnings == []
    # mdwrinkle plot names that run by the same options (its folder is checked, not guessed)
    import argparse

    from mdwrinkle.cli.plot import run_folder

    same = sets(*TINY[:2], "protocol.max_strain=0.025", *TINY[2:])[1::2]
    assert run_folder(argparse.Namespace(target=None, set=same)).resolve() == folder
    capsys.readouterr()
    other = [t.replace("protocol.delta=1e-3", "protocol.delta=5e-4") for t in same]
    (tmp_path / "runs" / folder.name.replace("0.001", "0.0005")).mkdir()
    folder.replace(tmp_path / "runs" / folder.name.replace("0.001", "0.0005"))
    assert main(["plot", *sets(*other)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "holds a run of another system (protocol.delta = 0.001 " \
        "there, 0.0005 here)" in err
    assert main(["plot", str(tmp_path), *sets("model.J=1")]) == 2
    assert "--set: names a run by its system" in capsys.readouterr().err


def test_after_run_warning_when_s_c_is_inside_but_nothing_grew():
    system = default_system().replace(model={"J": 0.05})
    prediction = {"onset_strain": 0.19976, "mode": 21}
    (warning,) = after_run_warnings(system, prediction, "completed", first_generation_seen=False)
    assert "s_c = 0.19976" in warning and "max_strain = 0.2" in warning and "\n" not in warning
    assert after_run_warnings(system, prediction, "completed", first_generation_seen=True) == []
    assert after_run_warnings(system, prediction, "breakdown", first_generation_seen=False) == []
    assert after_run_warnings(system, {"onset_strain": None, "mode": None}, "completed",
                              False) == []


def test_apply_overrides_names_the_key():
    system = configuration.apply_overrides(default_system(), {"model.J": 0.05, "noise.seed": 2})
    assert (system.model.J, system.noise.seed) == (0.05, 2)
    with pytest.raises(ParameterError, match="model.N: got 2"):
        configuration.apply_overrides(default_system(), [("model.N", 2)])

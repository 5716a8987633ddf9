"""Outputs (issue 19): summary.json against its JSON Schema, docs/outputs.md complete,
version and git commit recorded, plots listed only when drawn, the sweep's figure."""

import copy
import json
import re
from pathlib import Path

import jsonschema
import numpy as np
import pytest

import mdwrinkle
from mdwrinkle.cli import main
from mdwrinkle.runner.files import OBSERVABLE_COLUMNS, OBSERVABLE_UNITS
from mdwrinkle.runner.summary import RunSummary, schema

ROOT = Path(__file__).resolve().parent.parent
OUTPUTS_DOC = (ROOT / "docs" / "outputs.md").read_text()

#: A small quasi-static system that wrinkles (s_c = 0.0152, first generation ~0.016); ~1 s.
TINY = ["model.N=24", "model.R0=3.0", "model.J=0.01", "model.bending=neighbor",
        "protocol.kind=quasistatic", "protocol.delta=1e-3", "protocol.max_strain=0.025",
        "protocol.report_every=5", "protocol.trajectory_every=5", "protocol.checkpoint_every=10"]


def sets(texts):
    return [arg for text in texts for arg in ("--set", text)]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("outputs") / "run"
    assert main(["run", *sets(TINY), "--out", str(folder), "--quiet", "--no-plots"]) == 0
    return folder


def validator():
    jsonschema.Draft202012Validator.check_schema(schema())
    return jsonschema.Draft202012Validator(schema())


def test_summary_satisfies_its_schema_and_the_schema_can_fail(tiny_run):
    data = json.loads((tiny_run / "summary.json").read_text())
    check = validator()
    assert list(check.iter_errors(data)) == []
    assert data["first_generation"] is not None  # the event records are checked too

    def broken(change):
        bad = copy.deepcopy(data)
        change(bad)
        return list(check.iter_errors(bad))

    assert broken(lambda d: d.pop("warnings"))  # a key missing
    assert broken(lambda d: d.update(undocumented=1))  # a key docs/outputs.md does not list
    assert broken(lambda d: d.update(status="done"))
    assert broken(lambda d: d["first_generation"].pop("mode"))
    assert broken(lambda d: d["events"]["first_generation"].update(step=-1))
    assert broken(lambda d: d["versions"].update(git_commit="abc"))
    assert broken(lambda d: d.update(plots=["elsewhere.png"]))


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


def test_summary_names_the_version_and_commit(tiny_run):
    from mdwrinkle.version import git_commit

    versions = RunSummary.read(tiny_run).versions
    assert versions["mdwrinkle"] == mdwrinkle.__version__ == "0.2.0"
    git = git_commit()
    assert versions["git_commit"] == (None if git is None else git["commit"])
    assert versions["git_modified"] == (None if git is None else git["modified"])


def test_plots_are_listed_only_once_drawn(tiny_run, capsys):
    assert RunSummary.read(tiny_run).plots == []
    assert not (tiny_run / "plots").exists()
    assert main(["plot", str(tiny_run)]) == 0
    capsys.readouterr()
    listed = RunSummary.read(tiny_run).plots
    drawn = sorted(p.relative_to(tiny_run).as_posix() for p in (tiny_run / "plots").iterdir())
    assert listed == drawn and "plots/spectrogram.png" in listed
    assert list(validator().iter_errors(json.loads((tiny_run / "summary.json").read_text()))) == []


def test_plot_sweep_draws_onsets_against_the_key(tmp_path):
    from mdwrinkle.plots.sweep import plot_sweep

    rows = [{"model.J": 0.01, "model.N": 24, "linear_onset_strain": 0.015, "first_strain": 0.016,
             "first_mode": 12, "second_strain": None, "breakdown_strain": 0.02},
            {"model.J": 1.0, "model.N": 24, "linear_onset_strain": None, "first_strain": None,
             "first_mode": None, "second_strain": None, "breakdown_strain": None}]
    figure = plot_sweep(rows, "model.J", tmp_path / "s.png", keys=["model.J", "model.N"])
    (ax,) = figure.axes
    assert (tmp_path / "s.png").stat().st_size > 0
    assert ax.get_xscale() == "log" and ax.get_xlabel() == "model.J"
    labels = [line.get_label() for line in ax.get_lines()]
    assert labels == ["linear onset s_c (model.N = 24)", "first generation (model.N = 24)",
                      "breakdown (model.N = 24)"]  # nothing drawn for what no point has
    assert [t.get_text() for t in ax.texts] == ["n = 12"]
    # a text key: categories; an axes given: drawn there
    from mdwrinkle.plots.figure import new_figure

    mine = new_figure(4, 3)
    axes = mine.subplots()
    text_rows = [dict(rows[0], **{"model.bending": b}) for b in ("bond", "neighbor")]
    assert plot_sweep(text_rows, "model.bending", ax=axes) is mine
    assert [t.get_text() for t in axes.get_xticklabels()] == ["bond", "neighbor"]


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

"""The run's summary (mdwrinkle.runner.summary): summary.json against its JSON Schema,
version and git commit recorded, plots listed only once drawn."""

import copy
import json

import jsonschema
import pytest

import mdwrinkle
from mdwrinkle.cli import main
from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.summary import EventBrief, RunSummary, schema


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


def test_the_summary_read_back_writes_the_same_json(tiny_run):
    """RunSummary is the file's one layout: read, then written again, it is the file."""
    on_disk = json.loads((tiny_run / "summary.json").read_text())
    summary = RunSummary.read(tiny_run)
    assert summary.to_json() == on_disk
    assert RunSummary.from_json(summary.to_json()) == summary
    first = on_disk["events"]["first_generation"]
    assert summary.first_generation == EventBrief(
        strain=first["strain"], mode=first["mode"], growing_mode=first.get("growing_mode", first["mode"]),
        amplitude=first.get("amplitude"), centroid=first["band_centroid"],
        width=first["band_width"], look_resolution=first["look_resolution"])
    assert summary.event("first_generation") is summary.first_generation


def test_the_headlines_are_built_from_the_events():
    """The first generation lives until the second, or until the breakdown without one;
    a breakdown carries no mode."""
    fields = dict(status="completed", message="", finished=True, steps=10, final_strain=0.2,
                  linear_stability={}, stepper={}, conventions={}, parameters={}, versions={},
                  wall_seconds_this_call=1.0)
    first = {"strain": 0.10, "mode": 40, "growing_mode": 38, "amplitude": 0.01}
    second = {"strain": 0.13, "mode": 12}
    down = {"strain": 0.17, "mode": 9}
    both = RunSummary.from_events({"first_generation": first, "second_generation": second,
                                   "breakdown": down}, **fields)
    assert both.first_generation_life == pytest.approx(0.03)
    assert both.first_generation == EventBrief(0.10, 40, 38, 0.01)
    assert both.second_generation == EventBrief(0.13, 12, 12, None)
    assert both.breakdown == EventBrief(0.17) and both.breakdown.to_json() == {"strain": 0.17}
    alone = RunSummary.from_events({"first_generation": first, "breakdown": down}, **fields)
    assert alone.first_generation_life == pytest.approx(0.07) and alone.second_generation is None
    nothing = RunSummary.from_events({}, **fields)
    assert nothing.first_generation is None and nothing.first_generation_life is None


@pytest.mark.parametrize("content, words", [
    (None, "holds no summary.json"),
    ("{not json", "summary.json: damaged"),
    ("[1, 2]", "summary.json: not a run summary"),
    ('{"status": "completed"}', "summary.json: not a run summary"),
])
def test_a_missing_or_damaged_summary_is_refused_in_one_line(tmp_path, content, words):
    if content is not None:
        (tmp_path / "summary.json").write_text(content)
    with pytest.raises(ParameterError, match=words) as info:
        RunSummary.read(tmp_path)
    assert "\n" not in str(info.value)

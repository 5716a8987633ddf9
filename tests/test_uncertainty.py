"""Every event carries its uncertainty: the look bracket of its rule,
the first generation as a band (peak, power-weighted centroid, width), and
``mdwrinkle run --verify`` on every protocol (mdwrinkle.runner.verification)."""

import json

import jsonschema
import numpy as np
import pytest

from helpers.sample_runs import SMALL, sets
from mdwrinkle.cli import main
from mdwrinkle.runner.results import load_run
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.detect.events import OnsetCriteria, look_bracket, look_steps
from mdwrinkle.detect.spectra import band_moments
from mdwrinkle.errors import ParameterError
from mdwrinkle.protocols.protocol import Protocol
from mdwrinkle.protocols.registry import get_protocol
from mdwrinkle.runner.folder import SUMMARY_FILE, VERIFICATION_FOLDER, RunFolder
from mdwrinkle.runner.summary import RunSummary, schema
from mdwrinkle.runner.verification import (SHIFT_LIMIT, WARNING_PREFIX, compare_events,
                                           refined_system, shift_warnings)

# ------------------------------------------------------------ the band
def test_band_moments_of_a_two_peak_band():
    power = np.zeros(51)
    power[[20, 21, 22]] = [1.0, 0.5, 3.0]  # two peaks, the larger at 22
    band = band_moments(power, 20, 22)
    mean = (20 * 1.0 + 21 * 0.5 + 22 * 3.0) / 4.5
    assert band.peak == 22 and (band.lowest, band.highest) == (20, 22)
    assert band.centroid == pytest.approx(mean, rel=1e-14)
    assert band.width == pytest.approx(np.sqrt(((20 - mean) ** 2 * 1.0 + (21 - mean) ** 2 * 0.5
                                                + (22 - mean) ** 2 * 3.0) / 4.5), rel=1e-14)
    single = band_moments(power, 22, 22)
    assert (single.centroid, single.width) == (22.0, 0.0)
    flat = band_moments(np.zeros(51), 10, 12)  # no power: a flat band
    assert (flat.centroid, flat.width) == pytest.approx((11.0, np.sqrt(2 / 3)))
    with pytest.raises(ValueError, match="band 1 .. 3"):
        band_moments(power, 1, 3)


# ------------------------------------------------------------ the look bracket
def test_the_look_bracket_of_each_rule():
    amplitude = OnsetCriteria(threshold=1.0, detector="amplitude", interval_steps=100)
    prominence = OnsetCriteria(threshold=1.0, detector="prominence", interval_steps=100)
    assert look_steps("first_generation", amplitude) == 1
    assert look_steps("breakdown", prominence) == 1  # the crossing is looked for at every step
    assert look_steps("first_generation", prominence) == look_steps("second_generation",
                                                                    prominence) == 100
    assert look_bracket(300, 100, 1e-5) == pytest.approx((2e-3, 3e-3))
    assert look_bracket(305, 100, 1e-5) == pytest.approx((3e-3, 3.05e-3))  # at a breakdown
    assert look_bracket(7, 1, 5e-4) == pytest.approx((3e-3, 3.5e-3))
    assert look_bracket(1, 1, 5e-4) == (0.0, 5e-4)


def test_every_event_of_a_run_has_its_look_resolution_and_the_band(tiny_run):
    data = json.loads((tiny_run / SUMMARY_FILE).read_text())
    delta = data["parameters"]["protocol"]["delta"]
    record = data["events"]["first_generation"]
    assert record["look_bracket"] == pytest.approx([record["strain"] - delta, record["strain"]])
    assert record["look_resolution"] == pytest.approx(delta / 2)
    assert data["first_generation"]["look_resolution"] == record["look_resolution"]
    band = band_moments(np.array(record["spectrum_after"]), record["band_lowest_mode"],
                        record["band_highest_mode"])
    assert data["first_generation"]["centroid"] == record["band_centroid"] == band.centroid
    assert data["first_generation"]["width"] == record["band_width"] == band.width
    assert data["verification"] is None  # not verified


# ------------------------------------------------------------ the refined settings
def test_each_protocol_declares_its_refinement():
    finite = system_from_dict({"protocol": {"kind": "finite_rate"}})
    assert get_protocol("finite_rate").refined_options(finite, {"dt": 0.3, "scheme": "implicit"}) \
        == {"dt": 0.15, "scheme": "implicit"}  # an automatic dt: half the value it took
    cg = system_from_dict({"protocol": {"kind": "paper_cg", "ftol": 1e-9}})
    assert get_protocol("paper_cg").refined_options(cg, {}) == {"ftol": pytest.approx(1e-11)}
    qs = system_from_dict({"protocol": {"kind": "quasistatic", "delta": 1e-3}})
    assert get_protocol("quasistatic").refined_options(qs, {}) == {"delta": 5e-4}
    refined, keys = refined_system(qs, {})
    assert refined.protocol.delta == 5e-4 and keys == {"delta": 5e-4}
    assert Protocol.refined_options(get_protocol("quasistatic"), qs, {}) == {}  # the default


def test_a_protocol_without_refinement_is_refused(monkeypatch):
    qs = system_from_dict({"protocol": {"kind": "quasistatic"}})
    monkeypatch.setattr(type(get_protocol("quasistatic")), "refined_options",
                        Protocol.refined_options)
    with pytest.raises(ParameterError, match="--verify: protocol.kind = 'quasistatic' declares "
                                             "no refined rerun"):
        refined_system(qs, {})


def brief_summary(events, finished=True):
    return RunSummary.from_events(events, status="completed", message="", finished=finished,
                                  steps=10, final_strain=0.2, linear_stability={}, stepper={},
                                  conventions={}, parameters={}, versions={},
                                  wall_seconds_this_call=1.0)


def test_shifts_over_the_limit_and_events_of_one_run_are_warned_about():
    coarse = brief_summary({"first_generation": {"strain": 0.1345, "mode": 75, "band_centroid": 79.0},
                            "breakdown": {"strain": 0.1685}})
    fine = brief_summary({"first_generation": {"strain": 0.1345 + SHIFT_LIMIT, "mode": 83,
                                               "band_centroid": 79.5},
                          "second_generation": {"strain": 0.15, "mode": 30},
                          "breakdown": {"strain": 0.1705}}, finished=False)
    compared = compare_events(coarse, fine)
    assert compared["first_generation"]["shift"] == pytest.approx(SHIFT_LIMIT)
    assert compared["first_generation"]["refined_centroid"] == 79.5
    assert compared["second_generation"] == {"strain": None, "refined_strain": 0.15, "shift": None}
    assert compared["breakdown"]["shift"] == pytest.approx(0.002)
    lines = shift_warnings(compared, "protocol.dt = 0.15", fine)
    assert all(line.startswith(WARNING_PREFIX) for line in lines)
    assert not any("first generation" in line for line in lines)  # exactly the limit: no warning
    assert any("second generation is seen by the refined run only" in line for line in lines)
    assert any("breakdown moves by +0.002" in line for line in lines)
    assert any("unfinished" in line for line in lines)


# ------------------------------------------------------------ --verify on every protocol
#: Small systems of each protocol that wrinkle within seconds.
VERIFIED = {
    "finite_rate": [f"{k}={v}" for k, v in SMALL.items()],
    "quasistatic": ["model.N=24", "model.R0=3.0", "model.J=0.01", "model.bending=neighbor",
                    "protocol.kind=quasistatic", "protocol.delta=1e-3", "protocol.max_strain=0.025"],
    "paper_cg": ["model.N=48", "model.R0=4.0", "model.J=0.005", "protocol.kind=paper_cg",
                 "protocol.delta=2e-3", "protocol.max_strain=0.08", "protocol.ftol=1e-8",
                 "noise.symmetry_breaking=kick", "protocol.platform=Reference"],
}


@pytest.mark.parametrize("kind", VERIFIED)
def test_verify_reruns_refined_and_reports_each_shift(tmp_path, kind, capsys):
    out = tmp_path / "run"
    assert main(["run", *sets(VERIFIED[kind]), "--out", str(out), "--quiet", "--no-plots",
                 "--verify"]) == 0
    printed = capsys.readouterr()
    summary, fine = RunSummary.read(out), RunSummary.read(out / VERIFICATION_FOLDER)
    system = system_from_dict(summary.parameters)
    expected = get_protocol(kind).refined_options(system, summary.stepper)
    assert fine.parameters == system.replace(protocol=expected).to_dict()
    check = summary.verification
    assert check["refined"] == expected and check["folder"] == VERIFICATION_FOLDER
    assert summary.first_generation is not None and fine.first_generation is not None
    for name, entry in check["events"].items():
        mine, theirs = summary.event(name), fine.event(name)
        assert entry["strain"] == (mine and mine.strain)
        assert entry["refined_strain"] == (theirs and theirs.strain)
        if mine is not None and theirs is not None:
            assert entry["shift"] == theirs.strain - mine.strain
            assert mine.numerical_uncertainty == abs(entry["shift"])
            assert summary.events[name]["numerical_uncertainty"] == abs(entry["shift"])
        warned = any(w.startswith(f"{WARNING_PREFIX}the {name.replace('_', ' ')} moves")
                     for w in summary.warnings)
        assert warned == (entry["shift"] is not None
                          and abs(entry["shift"]) > SHIFT_LIMIT * (1 + 1e-9))
    data = json.loads((out / SUMMARY_FILE).read_text())
    assert list(jsonschema.Draft202012Validator(schema()).iter_errors(data)) == []
    first = summary.first_generation
    assert f"± {first.look_resolution:.2g} (between looks) ± {first.numerical_uncertainty:.2g} (verify)" \
        in printed.out
    assert "verification:" in printed.out
    for line in summary.warnings:
        if line.startswith(WARNING_PREFIX):
            assert line in printed.err
    # a second --verify reuses the finished refined run; a fresh start removes it
    assert main(["run", *sets(VERIFIED[kind]), "--out", str(out), "--quiet", "--no-plots",
                 "--verify"]) == 0
    assert "already complete" in capsys.readouterr().out
    assert RunSummary.read(out).verification == check == load_run(out).verification
    RunFolder(out).clear_outputs()
    assert not (out / VERIFICATION_FOLDER).exists()


def test_a_users_file_in_the_verification_folder_is_refused_and_kept(tmp_path):
    """verify/ is a run folder of its own: the parent's fresh start clears it through its
    manifest only, and a file of the user's in it is named (and kept with overwrite)."""
    out = tmp_path / "run"
    args = ["run", *sets(VERIFIED["quasistatic"]), "--out", str(out), "--quiet", "--no-plots"]
    assert main([*args, "--verify"]) == 0
    mine = out / VERIFICATION_FOLDER / "notes.txt"
    mine.write_text("mine")
    with pytest.raises(ParameterError, match="verify/notes.txt"):
        RunFolder(out).clear_outputs()
    RunFolder(out).clear_outputs(overwrite=True)
    assert mine.read_text() == "mine"
    assert sorted(p.name for p in (out / VERIFICATION_FOLDER).iterdir()) == ["notes.txt"]


def test_verify_refuses_an_unfinished_run(tmp_path):
    from mdwrinkle.runner.shrink_run import run_shrink
    from mdwrinkle.runner.verification import verify_run

    system = system_from_dict({"model": {"N": 24, "R0": 3.0},
                               "protocol": {"kind": "quasistatic", "delta": 1e-3,
                                            "max_strain": 0.02, "platform": "Reference"}})
    run_shrink(system, tmp_path / "run", max_steps=3)
    with pytest.raises(ParameterError, match="--verify: .* holds an unfinished run"):
        verify_run(tmp_path / "run")

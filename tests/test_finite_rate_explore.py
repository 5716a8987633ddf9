"""analysis/finite_rate_explore.py --quick: its tally line counts what the runs found."""

from analysis.finite_rate_explore import main, tally


def row(first, second, verdict):
    return {"first_generation": first, "second_generation": second, "verdict": verdict}


def test_tally_counts_first_detected_and_genuine_second_generations():
    event = {"strain": 0.1, "mode": 10}
    rows = [row(None, None, "no second generation"), row(event, None, "no second generation"),
            row(event, event, "localized (fold)"), row(event, event, "GENUINE")]
    line = tally(rows)
    assert line.startswith("4 runs: 3 with a first generation, 2 with a detected second generation, "
                           "1 genuine")


def test_quick_runs_the_implicit_scheme(tmp_path, monkeypatch, capsys):
    import analysis.finite_rate_explore as explore

    calls = []
    monkeypatch.setattr(explore, "run_candidate", lambda name, changes, out, overrides=None:
                        calls.append((name, overrides)) or row(None, None, "no second generation"))
    main(["--quick", "--only", "base", "--out", str(tmp_path)])
    assert calls == [("base_auto", {"protocol": {"scheme": "auto"}})]
    assert "1 runs: 0 with a first generation" in capsys.readouterr().out

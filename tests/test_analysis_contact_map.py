"""analysis/fig5_paper_cg_contact.py --tiny: the map's table against the run folder it made
(N = 48, paper_cg + the excluded volume through the collapse): each column recomputed from
the run's files, and each verdict consistent with the PR and modes the row reports."""

import json
from pathlib import Path

import numpy as np
import pytest

from analysis import fig5_paper_cg_contact as contact
from mdwrinkle.detect import long_wave
from mdwrinkle.detect.events import broken
from mdwrinkle.detect.spectra import ChainSpectrum
from mdwrinkle.runner.results import load_run
from runs import run_script

VERDICT = {"2nd": "second_generation", "fold": "fold"}


def table(text: str) -> list[dict]:
    lines = text.splitlines()
    start = lines.index(contact.TABLE_HEADER)
    names = contact.TABLE_HEADER.split()
    rows = []
    for line in lines[start + 1:]:
        if not line.strip():
            break
        cells = line.split()
        assert len(cells) == len(names), line
        rows.append(dict(zip(names, cells)))
    return rows


def value(cell: str):
    return None if cell == "-" else float(cell)


def test_the_contact_map_reads_the_long_wave_and_the_end_state_of_its_runs(tmp_path):
    text = run_script("fig5_paper_cg_contact", tmp_path)
    rows = table(text)
    folders = sorted((tmp_path / "sweeps" / "fig5_paper_cg_contact_paper_cg_tiny").glob("model.J_*"))
    assert len(rows) == len(folders) == 1
    (row,), (folder,) = rows, folders
    summary = json.loads((folder / "summary.json").read_text())
    first = summary["events"]["first_generation"]  # the tiny run must show its first generation
    assert value(row["s1"]) == pytest.approx(first["strain"], abs=5e-5)
    # the amplitude reading, from observables.csv: the first record above 0.01 a3
    obs = np.genfromtxt(folder / "observables.csv", delimiter=",", names=True, comments="#")
    over = np.flatnonzero(obs["outer_amplitude"] > 0.003)
    assert value(row["s1_amp"]) == (None if not len(over) else pytest.approx(obs["strain"][over[0]], abs=5e-5))
    low = first["band_lowest_mode"]
    assert int(row["n1lo"]) == low
    run = load_run(folder)
    outers = run.trajectory.xyz[:, :48, :2].astype(float)
    # the long wave's onset: the first frame after s1 whose allowed peak dominates, above 0.01 a3
    s2 = value(row["s2"])
    assert s2 is not None  # the tiny run goes past the collapse into lobes
    after = [(s, o) for s, o in zip(run.frame_strain, outers) if s > first["strain"]]
    qualifies = [(s, long_wave.classify(o, low)) for s, o in after]
    qualifies = [(s, w) for (s, w), (_, o) in zip(qualifies, after)
                 if w is not None and w.amplitude > 0.003 and w.mode == ChainSpectrum(o).dominant.mode]
    strain, wave = qualifies[0]
    assert s2 == pytest.approx(strain, abs=5e-5)
    assert int(row["n2"]) == wave.mode <= 0.8 * low
    assert value(row["PR2"]) == pytest.approx(wave.participation_ratio, abs=5e-4)
    assert VERDICT[row["long"]] == ("second_generation" if value(row["PR2"]) >= long_wave.PR_THRESHOLD
                                    else "fold")
    # the extended onset: the first qualifying frame from s2 on whose PR is at least the threshold
    extended = [(s, w) for s, w in qualifies if w.kind == "second_generation"]
    if extended:
        assert value(row["s_ext"]) == pytest.approx(extended[0][0], abs=5e-5)
        assert int(row["n_ext"]) == extended[0][1].mode and value(row["s_ext"]) >= s2
    else:
        assert row["s_ext"] == row["n_ext"] == "-"
    # the end state, from final_state.npz
    final = run.final_state
    x = np.asarray(final["positions"], float)
    pr = long_wave.participation_ratio(x[:48])
    assert value(row["PR_end"]) == pytest.approx(pr, abs=5e-4)
    assert int(row["n_end"]) == ChainSpectrum(x[:48]).dominant.mode
    dominant = ChainSpectrum(x[:48]).dominant.mode
    if long_wave.classify(x[:48], low).mode == dominant:  # a long wave dominates the end state
        assert VERDICT[row["end"]] == ("second_generation" if pr >= long_wave.PR_THRESHOLD else "fold")
    else:
        assert row["end"] == "-"
    assert row["cross"] == ("yes" if broken(x) or "breakdown" in summary["events"] else "no")
    assert value(row["s_end"]) == pytest.approx(0.094, abs=1e-9)
    assert value(row["rms_end"]) > 0
    # Newton + the term from the end state: a converged minimum (three rigid motions, then > 0)
    assert row["Nt_ok"] == "yes" and abs(value(row["lam1"])) < 1e-8 < value(row["lam4"])
    if row["Nt"] != "-":
        assert VERDICT[row["Nt"]] == ("second_generation" if value(row["Nt_PR"]) >= long_wave.PR_THRESHOLD
                                      else "fold")
    assert row["Nt_x"] == "no"
    assert "paper_cg: s1: 1 J, no fit; s2: 1 J, no fit" in text
    assert (tmp_path / "fig5_paper_cg_contact.txt").read_text().strip() in text


def test_the_stop_is_past_the_linear_onset_and_a_j_without_one_is_refused():
    from mdwrinkle.config.schema import load_system
    from analysis.lib import paths

    system = load_system(paths.ROOT / "systems" / "paper_cg.toml")
    assert contact.stop_at(system.replace(model={"J": 0.005}).model, "paper_cg") == pytest.approx(
        1.3 * 0.0631, abs=2e-4)
    with pytest.raises(ValueError, match=r"^model.J = 50.0: no linear onset"):
        contact.stop_at(system.replace(model={"J": 50.0}).model, "paper_cg")


#: Outer chains (N = 200) of real runs of the map (fig5_paper_cg_contact.py --quick, paper_cg +
#: the excluded volume, delta 1e-4), with the lowest mode n1 of each run's first-generation band:
#: J = 0.002 at the long wave's onset (s = 0.0476, the collapse), J = 0.01 at the end (s = 0.116,
#: the CG's coarsening folds), and Newton + the term from J = 0.005's end (s = 0.082, a minimum).
REAL_STATES = Path(__file__).parent / "data" / "contact_map_states.npz"


@pytest.mark.parametrize("name, kind, mode, pr", [
    ("cg_onset_J0.002_s0.0476", "fold", 59, (0.05, 0.09)),
    ("cg_end_J0.01_s0.116", "fold", 6, (0.3, 0.4)),
    ("newton_J0.005_s0.082", "second_generation", 2, (0.6, 2.0 / 3.0)),
])
def test_the_detector_on_the_states_of_real_runs(name, kind, mode, pr):
    """The CG's collapse is a localized fold, its later coarsening still below the threshold;
    the minimum Newton finds under it is an extended long wave (n = 2, PR 0.62)."""
    with np.load(REAL_STATES) as data:
        outer, n1 = data[name], int(data[f"n1_{name}"])
    wave = long_wave.classify(outer, n1)
    assert wave.kind == kind and wave.mode == mode and mode <= 0.8 * n1
    assert pr[0] < wave.participation_ratio < pr[1]
    assert long_wave.describe(outer)["pattern"] == ("extended" if kind == "second_generation" else "fold")

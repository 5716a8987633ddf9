"""The finite-rate figure scripts (python -m analysis.fig5_rate, python -m analysis.wavelength_rate)
in their --tiny mode (N = 24, 3 J values, 2 rates).

Every number the scripts print or tabulate is checked against an independent
computation: the sweep's rows, the saved spectra, the dispersion of
mdwrinkle.theory.stability, scipy's linear regression, and a second quadrature of
the accumulated growth.
"""

from __future__ import annotations

import csv
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import cumulative_trapezoid, solve_ivp
from scipy.stats import linregress

from mdwrinkle import sweep
from mdwrinkle.config.schema import load_system
from mdwrinkle.theory.stability import circular_equilibrium, dispersion, with_J

from runs import ROOT, run_script

from analysis.lib import rate_onset

TINY_MODEL = {"N": 24, "R0": 1.8}


def row_radius(row: dict, strain: float) -> float:
    """The outer radius in a run's observables.csv at ``strain`` (read with the csv module)."""
    with (Path(row["folder"]) / "observables.csv").open(newline="") as handle:
        lines = [line for line in handle if not line.startswith("#")]
    for r in csv.DictReader(lines):
        if abs(float(r["strain"]) - strain) < 1e-9:
            return float(r["outer_radius"])
    raise AssertionError(f"no observables row at strain {strain}")


def read_csv(path: Path) -> list[dict]:
    with path.open(newline="") as handle:
        return [{k: (None if v == "" else sweep.parse_value(v)) for k, v in row.items()}
                for row in csv.DictReader(handle)]


def tiny_model(J: float):
    return with_J(load_system(ROOT / "mdwrinkle" / "systems" / "default.toml")
                  .replace(model=TINY_MODEL).model, J)


def printed_fit(text: str, label: str) -> tuple[float, float]:
    """(beta, stderr) of the fit line ``label: ... beta = B +- E`` in ``text``."""
    found = re.search(re.escape(label) + r": \S+ = \S+ J\^beta, beta = (\S+) \+- (\S+) ", text)
    assert found, f"no fit line {label!r} in:\n{text}"
    return float(found.group(1)), float(found.group(2))


def check_fit(text: str, label: str, J, y) -> None:
    """The printed exponent is scipy's log-log regression (printed to 4 decimals)."""
    fit = linregress(np.log(J), np.log(y))
    beta, err = printed_fit(text, label)
    assert beta == pytest.approx(fit.slope, abs=5.1e-5)
    assert err == pytest.approx(fit.stderr, abs=5.1e-5)


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """Both scripts into one folder (the second reuses the first one's sweep)."""
    out = tmp_path_factory.mktemp("rate")
    return out, run_script("fig5_rate", out), run_script("wavelength_rate", out)


def test_fig5_rate_table_is_the_sweep(outputs):
    out, text, _ = outputs
    table = read_csv(out / "fig5_rate_table.csv")
    rows = sweep.read_table(out / "sweeps" / "fig5_rate_tiny" / "sweep.csv")
    assert len(table) == len(rows) == 6
    assert sorted({t["rate"] for t in table}) == [3e-4, 1e-3]
    assert sorted({t["J"] for t in table}) == [0.005, 0.01, 0.03]
    for t, r in zip(table, rows):
        assert (t["rate"], t["J"], t["max_strain"]) == (
            r["protocol.rate"], r["model.J"], r["protocol.max_strain"])
        for key in ("first_strain", "first_mode", "second_strain", "breakdown_strain", "status"):
            assert t[key] == r[key], key
        # every point reached its first generation before its own max_strain
        assert t["first_strain"] is not None and t["first_strain"] < t["max_strain"]
        assert t["final_strain"] <= t["max_strain"] + 1e-12
    assert (out / "fig5_rate.png").stat().st_size > 5000


def test_fig5_rate_events_and_onsets_independently(outputs):
    """First mode = peak of the saved spectrum at the event; s_c = zero of the dispersion."""
    out, _, _ = outputs
    table = read_csv(out / "fig5_rate_table.csv")
    rows = sweep.read_table(out / "sweeps" / "fig5_rate_tiny" / "sweep.csv")
    for t, r in zip(table, rows):
        with np.load(Path(r["folder"]) / "spectra.npz") as data:
            strains, power = data["strain"], data["outer"]
        (i,) = np.flatnonzero(np.isclose(strains, t["first_strain"], rtol=0, atol=1e-9))
        amplitude = 2.0 * np.sqrt(power[i])
        amplitude[-1] /= 2.0  # N even: the zigzag bin is real
        assert 2 + int(np.argmax(amplitude[2:])) == t["first_mode"]
        assert amplitude[t["first_mode"]] > 0.01 * 0.3  # onset_fraction * a3
        # s_c: the lowest eigenvalue changes sign there (1e-6 of strain either side)
        model = tiny_model(t["J"])
        assert np.nanmin(dispersion(model, t["s_c"] - 1e-6)) > 0
        assert np.nanmin(dispersion(model, t["s_c"] + 1e-6)) < 0
        assert int(np.nanargmin(dispersion(model, t["s_c"] + 1e-6))) == t["n_c"]


def test_fig5_rate_fits_and_second_generation_threshold(outputs):
    out, text, _ = outputs
    table = read_csv(out / "fig5_rate_table.csv")
    first_rate = [t for t in table if t["rate"] == 3e-4]
    check_fit(text, "[default] quasi-static s_c", [t["J"] for t in first_rate],
              [t["s_c"] for t in first_rate])
    for rate in (3e-4, 1e-3):
        mine = [t for t in table if t["rate"] == rate]
        check_fit(text, f"[default] rate {rate:g} first generation, all J",
                  [t["J"] for t in mine], [t["first_strain"] for t in mine])
        broken = [t for t in mine if t["breakdown_strain"] is not None]
        if len(broken) >= 3:
            check_fit(text, f"[default] rate {rate:g} breakdown", [t["J"] for t in broken],
                      [t["breakdown_strain"] for t in broken])
        second = sorted((t["J"], t["second_strain"] is not None) for t in mine)
        line = re.search(rf"^\[default\] rate {rate:g}: second generation in (\d+) of 3 J values; "
                         r"(.*)$", text, flags=re.M)
        assert line and int(line.group(1)) == sum(has for _, has in second)
        with_second = [J for J, has in second if has]
        if with_second and with_second[-1] == second[-1][0]:
            assert "no threshold in the range" in line.group(2)
        else:
            later = [J for J, _ in second if not with_second or J > with_second[-1]]
            assert line.group(2) == f"none before breakdown or max_strain for J >= {later[0]:g}"


def test_wavelength_rate_modes_independently(outputs):
    """n_fast = argmin of the dispersion at s1; n_acc maximizes a trapezoid-rule growth
    integral (to 1 %); lambda_first = the wavelength of the run's first-generation event."""
    out, _, text = outputs
    assert "(reused)" in text  # the points of fig5_rate.py --tiny
    table = read_csv(out / "wavelength_rate_table.csv")
    rows = {(r["protocol.rate"], r["model.J"]): r for r in
            sweep.read_table(out / "sweeps" / "fig5_rate_tiny" / "sweep.csv")}
    assert len(table) == 6 and {t["rate"] for t in table} == {3e-4, 1e-3}
    for t in table:
        row = rows[(t["rate"], t["J"])]
        assert (t["first_strain"], t["first_mode"]) == (row["first_strain"], row["first_mode"])
        model = tiny_model(t["J"])
        s1 = t["first_strain"]
        eig = dispersion(model, s1)
        assert t["fastest_mode"] == 2 + int(np.nanargmin(eig[2:]))
        # accumulated growth, independently: the lag ODE d s_eff/dt = (rate t - s_eff)/tau
        # integrated by scipy, then the trapezoid rule on a grid 4x finer than the script's
        rate, tau = t["rate"], rate_onset.breathing_time(model)
        strains = np.linspace(0.0, s1, 4 * int(round(s1 / 1e-3)) + 1)
        lag = solve_ivp(lambda time, y: [(rate * time - y[0]) / tau], (0.0, s1 / rate), [0.0],
                        t_eval=strains / rate, rtol=1e-10, atol=1e-14).y[0]
        sigma = np.array([np.clip(-np.nan_to_num(dispersion(model, s), nan=np.inf), 0, None)
                          for s in lag])
        growth = cumulative_trapezoid(sigma, strains, axis=0)[-1]
        growth[:2] = 0.0
        assert growth[t["accumulated_mode"]] >= 0.99 * growth.max()
        # the lagged state: its circular equilibrium has the measured outer radius
        assert circular_equilibrium(model, t["effective_strain"])[0] == pytest.approx(
            row_radius(row, s1), rel=1e-9)
        assert t["fastest_mode_lagged"] == 2 + int(np.nanargmin(
            dispersion(model, t["effective_strain"])[2:]))
        # lambda at the observed mode: the run's own measured wavelength (radius of the rings)
        assert t["lambda_first"] == pytest.approx(row["first_wavelength"], rel=1e-6)
        assert t["lambda_first"] / t["lambda_fastest"] == pytest.approx(
            t["fastest_mode"] / t["first_mode"], rel=1e-9)
    slow = [t for t in table if t["rate"] == 3e-4]
    J = [t["J"] for t in slow]
    check_fit(text, "rate 0.0003 lambda_first, all J", J, [t["lambda_first"] for t in slow])
    check_fit(text, "quasi-static n_c at s_c", J, [t["lambda_c"] for t in slow])
    assert (out / "wavelength_rate.png").stat().st_size > 5000

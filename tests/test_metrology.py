"""Tests of the wrinkle metrology (Fig. 2): fits, synthetic data, CSV and command line."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from mdwrinkle import cli

from mdwrinkle.theory import continuum
from mdwrinkle.theory import metrology as m
from mdwrinkle.errors import ParameterError

PAPER = m.PAPER


def pulls(seeds, n=20):
    """(E_fit - E) / dE and (m_fit - 1/3) / dm over synthetic data sets."""
    results = [m.fit_metrology(m.synthetic_data(n, seed)) for seed in seeds]
    e = np.array([(r.youngs_modulus - PAPER.E) / r.youngs_modulus_err for r in results])
    x = np.array([(r.exponent - 1 / 3) / r.exponent_err for r in results])
    return e, x


# --------------------------------------------------------------------------
# the straight-line fit with errors in both axes
# --------------------------------------------------------------------------
def test_fit_line_without_abscissa_errors_matches_weighted_polyfit():
    rng = np.random.default_rng(1)
    x = np.linspace(0, 10, 15)
    sy = rng.uniform(0.5, 1.5, x.size)
    y = 2.0 - 0.7 * x + sy * rng.standard_normal(x.size)
    fit = m.fit_line(x, y, np.zeros_like(x), sy)
    coef, cov = np.polyfit(x, y, 1, w=1 / sy, cov=True)
    np.testing.assert_allclose([fit.slope, fit.intercept], coef, rtol=1e-9)
    np.testing.assert_allclose([fit.slope_err, fit.intercept_err], np.sqrt(np.diag(cov)), rtol=1e-5)


@pytest.mark.parametrize("fixed", [{}, {"intercept": 0.0}])
def test_fit_line_is_symmetric_under_exchange_of_axes(fixed):
    # ordinary least squares is not: regressing x on y gives a different line
    rng = np.random.default_rng(2)
    t = np.linspace(1, 10, 25)
    sx, sy = np.full(t.size, 0.8), np.full(t.size, 0.3)
    x, y = t + sx * rng.standard_normal(t.size), 0.5 * t + sy * rng.standard_normal(t.size)
    forward, backward = m.fit_line(x, y, sx, sy, **fixed), m.fit_line(y, x, sy, sx, **fixed)
    assert forward.slope * backward.slope == pytest.approx(1.0, rel=1e-8)
    assert forward.intercept == pytest.approx(-backward.intercept * forward.slope, abs=1e-8)
    ols_forward, ols_backward = np.polyfit(x, y, 1)[0], np.polyfit(y, x, 1)[0]
    assert abs(ols_forward * ols_backward - 1) > 0.02


def test_fit_line_with_fixed_slope_is_a_weighted_mean():
    x, y = np.array([1.0, 2.0, 3.0, 4.0]), np.array([1.2, 1.9, 3.3, 3.8])
    sx, sy = np.full(4, 0.1), np.array([0.1, 0.2, 0.1, 0.3])
    fit = m.fit_line(x, y, sx, sy, slope=1.0)
    weights = 1 / (sy**2 + sx**2)
    assert fit.intercept == pytest.approx(np.sum(weights * (y - x)) / weights.sum(), rel=1e-10)
    assert fit.slope == 1.0 and fit.slope_err == 0.0 and fit.dof == 3


# --------------------------------------------------------------------------
# recovering the paper's modulus and exponent from synthetic data
# --------------------------------------------------------------------------
@pytest.mark.parametrize("seed", range(6))
def test_fit_recovers_modulus_and_exponent_on_synthetic_data(seed):
    result = m.fit_metrology(m.synthetic_data(20, seed))
    assert abs(result.youngs_modulus - PAPER.E) < 3 * result.youngs_modulus_err
    assert abs(result.exponent - 1 / 3) < 3 * result.exponent_err
    assert 0.02 < result.youngs_modulus_err / result.youngs_modulus < 0.2
    assert result.bending_modulus(1e-4) == pytest.approx(
        continuum.bending_modulus(result.youngs_modulus, PAPER.w, 1e-4, PAPER.nu), rel=1e-12)


def test_stated_uncertainties_are_calibrated():
    e, x = pulls(range(100, 400))
    for pull in (e, x):
        assert 0.58 < np.mean(np.abs(pull) < 1) < 0.78  # 68 % within one standard deviation
        assert abs(np.mean(pull)) < 0.2
        assert 0.85 < np.std(pull) < 1.2


def test_fit_is_exact_on_noiseless_data():
    data = m.synthetic_data(8, 0)
    exact = dataclasses.replace(
        data, h=np.geomspace(PAPER.h_min, PAPER.h_max, 8),
        wavelength=continuum.wavelength_material(PAPER.E, PAPER.w, PAPER.nu,
                                                 np.geomspace(PAPER.h_min, PAPER.h_max, 8),
                                                 data.R, data.R_f, data.P_f),
    )
    result = m.fit_metrology(exact)
    assert result.youngs_modulus == pytest.approx(PAPER.E, rel=1e-10)
    assert result.exponent == pytest.approx(1 / 3, rel=1e-8)
    lo, hi = result.wavelength_range
    assert lo == pytest.approx(exact.wavelength.min(), rel=1e-10)
    assert hi == pytest.approx(exact.wavelength.max(), rel=1e-10)


def test_h_min_leaves_out_thin_strips():
    data = m.synthetic_data(12, 4)
    result = m.fit_metrology(data, h_min=50e-6)
    assert result.n_total == 12 and result.n_used == int(np.sum(data.h >= 50e-6)) < 12
    with pytest.raises(ParameterError, match="h_min"):
        m.fit_metrology(data, h_min=1.0)


def test_synthetic_data_is_seeded_and_follows_the_paper():
    a, b, c = m.synthetic_data(30, 7), m.synthetic_data(30, 7), m.synthetic_data(30, 8)
    np.testing.assert_array_equal(a.wavelength, b.wavelength)
    assert not np.allclose(a.h, c.h)
    np.testing.assert_allclose(a.R_f / a.R, 1 - PAPER.shrink)
    np.testing.assert_allclose(a.h_err / a.h, PAPER.h_scatter)
    assert 0.7 * PAPER.h_min < a.h.min() and a.h.max() < 1.3 * PAPER.h_max
    assert np.all(np.abs(a.R / PAPER.R - 1) < 0.1) and np.all(np.abs(a.P_f / PAPER.P_f - 1) < 0.1)


def test_predicted_range_for_the_papers_balloons():
    lo, hi = m.predicted_wavelength_range()
    # lambda ~ h: the ratio is that of the thicknesses
    assert hi / lo == pytest.approx(PAPER.h_max / PAPER.h_min, rel=1e-12)
    n_thin = continuum.n0(continuum.bending_modulus(PAPER.E, PAPER.w, PAPER.h_min, PAPER.nu), PAPER.R,
                          continuum.tension((1 - PAPER.shrink) * PAPER.R, PAPER.P_f))
    assert lo == pytest.approx(2 * np.pi * (1 - PAPER.shrink) * PAPER.R / n_thin, rel=1e-12)
    assert 1e-3 < lo < hi < 1e-2  # millimetre wrinkles on a 15 cm balloon, as in Fig. 1


# --------------------------------------------------------------------------
# data validation and CSV
# --------------------------------------------------------------------------
def test_csv_round_trip(tmp_path):
    data = dataclasses.replace(m.synthetic_data(9, 3), P_f_err=np.full(9, 20.0))
    back = m.read_csv(m.write_csv(data, tmp_path / "sub" / "data.csv"))
    for field in dataclasses.fields(m.BalloonData):
        np.testing.assert_array_equal(getattr(back, field.name), getattr(data, field.name))


def test_csv_ignores_comments_and_extra_columns(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text(
        "# balloons of 2007\n"
        "balloon,h,h_err,R,R_f,P_f,wavelength,wavelength_err\n"
        "A,1e-4,1e-5,0.15,0.1425,3100,5e-3,2e-4\n"
        "B,5e-5,5e-6,0.15,0.1425,3100,2.6e-3,1e-4\n"
    )
    data = m.read_csv(path)
    np.testing.assert_array_equal(data.h, [1e-4, 5e-5])
    np.testing.assert_array_equal(data.R_err, [0.0, 0.0])


@pytest.mark.parametrize("column", ["R", "R_f", "P_f", "h"])
def test_abscissa_error_is_first_order_propagation(column):
    data = m.synthetic_data(5, 0)
    rel = 0.03
    errors = {"h_err": 1e-12 * data.h} | {f"{column}_err": rel * getattr(data, column)}
    one = dataclasses.replace(data, **errors)
    # numerical d ln X / d ln(column)
    step = 1e-6
    bumped = dataclasses.replace(data, **{column: getattr(data, column) * (1 + step)})
    log_slope = np.log(bumped.scaling_variable / data.scaling_variable) / np.log1p(step)
    np.testing.assert_allclose(one.scaling_variable_rel_err, np.abs(log_slope) * rel, rtol=1e-5)


HEADER = ",".join(m.REQUIRED_COLUMNS)
GOOD_ROW = ["1e-4", "1e-5", "0.15", "0.1425", "3100", "5e-3", "2e-4"]


def csv_with(tmp_path, column, text):
    row = list(GOOD_ROW)
    row[m.REQUIRED_COLUMNS.index(column)] = text
    path = tmp_path / "bad.csv"
    path.write_text(HEADER + "\n" + ",".join(GOOD_ROW) + "\n" + ",".join(row) + "\n")
    return path


@pytest.mark.parametrize("column,text", [
    ("h", "-1e-4"), ("R", "0"), ("P_f", "nan"), ("wavelength", "inf"),
    ("wavelength_err", "0"), ("h_err", "abc"), ("R_f", ""),
])
def test_bad_csv_values_name_the_column(tmp_path, column, text):
    with pytest.raises(ParameterError, match=f"column '{column}' row 2"):
        m.read_csv(csv_with(tmp_path, column, text))


def test_missing_column_is_named(tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("h,h_err,R,R_f,P_f,wavelength\n1e-4,1e-5,0.15,0.14,3100,5e-3\n")
    with pytest.raises(ParameterError, match="column 'wavelength_err' is missing"):
        m.read_csv(path)


def test_unreadable_or_empty_csv(tmp_path):
    with pytest.raises(ParameterError, match="cannot read"):
        m.read_csv(tmp_path / "absent.csv")
    (tmp_path / "empty.csv").write_text(HEADER + "\n")
    with pytest.raises(ParameterError, match="no data rows"):
        m.read_csv(tmp_path / "empty.csv")


def test_columns_of_different_lengths():
    data = m.synthetic_data(4, 0)
    with pytest.raises(ParameterError, match="column 'wavelength' has 3 rows"):
        dataclasses.replace(data, wavelength=data.wavelength[:3])


def test_data_is_read_only():
    data = m.synthetic_data(4, 0)
    with pytest.raises(ValueError):
        data.h[0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        data.h = data.h


@pytest.mark.parametrize("kwargs,name", [({"w": 0.0}, "w"), ({"w": np.nan}, "w"),
                                         ({"nu": 0.6}, "nu"), ({"nu": -1.0}, "nu")])
def test_bad_material_parameters(kwargs, name):
    with pytest.raises(ParameterError, match=rf"^{name} "):
        m.fit_metrology(m.synthetic_data(5, 0), **kwargs)


def test_synthetic_needs_three_balloons():
    with pytest.raises(ParameterError, match="synthetic"):
        m.synthetic_data(2)


def test_format_uncertain():
    assert m.format_uncertain(2.7123e8, 0.3e8) == "(2.71 +/- 0.30) x 10^8"
    assert m.format_uncertain(0.3361, 0.0152) == "0.336 +/- 0.015"


# --------------------------------------------------------------------------
# command line
# --------------------------------------------------------------------------
def test_cli_synthetic_fit_and_plot(tmp_path, capsys):
    csv_path, png = tmp_path / "data.csv", tmp_path / "fig2.png"
    assert cli.main(["metrology", str(csv_path), "--synthetic", "15", "--seed", "3", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "Young's modulus E = (" in out and "m = 0." in out and "predicted wavelength" in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the same file read back gives the same report
    assert cli.main(["metrology", str(csv_path)]) == 0
    again = capsys.readouterr().out
    assert again.splitlines() == out.splitlines()[1:-1]
    expected = m.fit_metrology(m.synthetic_data(15, 3))
    assert m.format_uncertain(expected.youngs_modulus, expected.youngs_modulus_err) in again


def test_cli_options_reach_the_fit(tmp_path, capsys):
    csv_path = m.write_csv(m.synthetic_data(12, 1), tmp_path / "d.csv")
    assert cli.main(["metrology", str(csv_path), "--width", "1e-2", "--poisson", "0.3", "--h-min", "4e-5"]) == 0
    out = capsys.readouterr().out
    expected = m.fit_metrology(m.read_csv(csv_path), w=1e-2, nu=0.3, h_min=4e-5)
    assert f"({expected.n_used} used" in out and "w = 10 mm, nu = 0.3" in out
    assert m.format_uncertain(expected.youngs_modulus, expected.youngs_modulus_err) in out


@pytest.mark.parametrize("argv,message", [
    (["{dir}/absent.csv"], "cannot read"),
    (["{dir}/d.csv", "--seed", "2"], "--seed"),
    (["{dir}/d.csv", "--synthetic", "5"], "refusing to overwrite"),
    (["{dir}/new.csv", "--synthetic", "2"], "at least|>= 3"),
    (["{dir}/d.csv", "--poisson", "0.7"], "nu"),
])
def test_cli_errors_are_one_line_messages(tmp_path, capsys, argv, message):
    m.write_csv(m.synthetic_data(5, 0), tmp_path / "d.csv")
    assert cli.main(["metrology"] + [a.format(dir=tmp_path) for a in argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mdwrinkle metrology: error: ") and len(err.strip().splitlines()) == 1
    assert re.search(message, err)


# --------------------------------------------------------------------------
# degenerate data and messages
# --------------------------------------------------------------------------
def identical_balloons(n=3):
    one = m.synthetic_data(3, 0)
    return m.BalloonData(**{f.name: np.repeat(getattr(one, f.name)[:1], n)
                            for f in dataclasses.fields(one)})


def test_identical_balloons_are_refused():
    with pytest.raises(ParameterError, match="exponent is undetermined") as info:
        m.fit_metrology(identical_balloons())
    assert "\n" not in str(info.value)


def test_abscissae_within_their_errors_are_refused_and_spread_ones_fit():
    data = m.synthetic_data(6, 0)
    # squeeze h to within 1 % of its mean: X spreads 1 %, its errors are 10 %
    squeezed = dataclasses.replace(data, h=data.h.mean() * (1 + 0.01 * np.linspace(-0.5, 0.5, 6)))
    with pytest.raises(ParameterError, match="undetermined"):
        m.fit_metrology(squeezed)
    assert m.fit_metrology(data).n_used == 6


def test_too_few_balloons_does_not_blame_h_min():
    two = m.synthetic_data(3, 0).select(np.array([True, True, False]))
    with pytest.raises(ParameterError) as info:
        m.fit_metrology(two)
    assert "h_min" not in str(info.value) and "at least 3" in str(info.value)
    data = m.synthetic_data(5, 0)
    with pytest.raises(ParameterError, match=r"^h_min: only 0 of 5") as info:
        m.fit_metrology(data, h_min=1.0)
    largest = float(str(info.value).split("h_min <= ")[1].split()[0])
    assert largest == np.sort(data.h)[-3]
    assert m.fit_metrology(data, h_min=largest).n_used == 3


def test_messages_show_plain_numbers():
    data = m.synthetic_data(3, 0)
    with pytest.raises(ParameterError) as info:
        dataclasses.replace(data, h=np.array([1e-5, -2.5e-5, 3e-5]))
    assert "row 2: -2.5e-05 is not" in str(info.value) and "np." not in str(info.value)


def test_cli_plot_without_suffix_reports_the_file_written(tmp_path, capsys):
    csv_path = m.write_csv(m.synthetic_data(5, 0), tmp_path / "d.csv")
    target = tmp_path / "new" / "figA"
    assert cli.main(["metrology", str(csv_path), "--plot", str(target)]) == 0
    written = capsys.readouterr().out.strip().splitlines()[-1]
    assert written == f"wrote {target}.png"
    assert (tmp_path / "new" / "figA.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not target.exists()
    assert cli.main(["metrology", str(csv_path), "--plot", str(tmp_path / "fig.v2")]) == 2
    assert "unknown image format '.v2'" in capsys.readouterr().err


def test_a_duplicated_column_is_refused_not_read_as_its_last_copy(tmp_path):
    """An extra column of 1s named h would give E = 6.6e-5 Pa instead of 2.3e8 Pa if the
    reader kept the last duplicate: it is refused, naming the column."""
    good = m.write_csv(m.synthetic_data(8, 0), tmp_path / "good.csv")
    lines = good.read_text().splitlines()
    header_at = next(i for i, line in enumerate(lines) if not line.startswith("#"))
    lines[header_at] += ",h"
    lines[header_at + 1:] = [line + ",1" for line in lines[header_at + 1:]]
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(ParameterError, match="column 'h' appears 2 times"):
        m.read_csv(bad)
    assert len(m.read_csv(good)) == 8


def test_a_csv_beyond_the_size_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    path = m.write_csv(m.synthetic_data(8, 0), tmp_path / "data.csv")
    monkeypatch.setattr(m, "MAX_CSV_BYTES", path.stat().st_size - 1)
    with pytest.raises(ParameterError, match="bytes; accepted: at most"):
        m.read_csv(path)

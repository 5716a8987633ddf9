"""Checks of the mode-by-mode linear stability of Eq. (sim) (mdwrinkle.theory.stability).

The independent references are NumPy finite differences of
:func:`mdwrinkle.model.reference.forces` (itself validated against finite
differences of the energy): the full ``4N x 4N`` Cartesian Hessian for small N
and the 4x4 coupling blocks of one cell for N = 200.  Central differences with
a step of ``1e-6 R0`` carry an error of about 1e-10 of the largest eigenvalue
(truncation ``h^2 F'''``), far below every tolerance used here.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from mdwrinkle import cli

from mdwrinkle.model import reference

from mdwrinkle.theory import stability
from mdwrinkle.errors import ParameterError
from mdwrinkle.model.geometry import ring
from mdwrinkle.config.schema import ModelParameters

BENDINGS = ("neighbor", "bond")
FD_STEP = 1e-6  # relative to R0


# ------------------------------------------------------------------ helpers
def circle(model: ModelParameters, strain: float) -> np.ndarray:
    """The circular equilibrium of :func:`stability.circular_equilibrium` as positions."""
    r1, r2 = stability.circular_equilibrium(model, strain)
    return np.vstack((ring(r1, model.N), ring(r2, model.N)))


def force_derivative(model, strain, x, flat_index, step):
    """``-(F(x + h e_k) - F(x - h e_k)) / 2h``: column k of the Hessian, ``(2N, 2)``."""
    a2 = model.a2_at(strain)
    shifted = []
    for sign in (1.0, -1.0):
        y = x.copy().ravel()
        y[flat_index] += sign * step
        shifted.append(reference.forces(y.reshape(x.shape), model, a2))
    return -(shifted[0] - shifted[1]) / (2.0 * step)


def full_hessian(model: ModelParameters, strain: float) -> np.ndarray:
    """Cartesian ``4N x 4N`` Hessian of Eq. (sim) by central differences of the forces."""
    x = circle(model, strain)
    step = FD_STEP * model.R0
    columns = [force_derivative(model, strain, x, k, step).ravel() for k in range(x.size)]
    h = np.array(columns).T
    return 0.5 * (h + h.T)


def block_spectrum(model: ModelParameters, strain: float) -> np.ndarray:
    """Eigenvalues of all H(n), n = 0 .. N-1 (each 0 < n < N/2 twice), sorted."""
    hessians = stability.mode_hessians(model, strain)
    values = np.linalg.eigvalsh(hessians)
    n = np.arange(len(values))
    twice = (n > 0) & (2 * n != model.N)
    return np.sort(np.concatenate((values.ravel(), values[twice].ravel())))


def neighbor_closed_form(model: ModelParameters) -> float:
    """Onset of the zigzag under "neighbor" bending (docs/stability.md)."""
    c2 = 4.0 * math.sin(math.pi / model.N) ** 2
    k = 1.0 / model.V1 + 1.0 / model.V2
    return model.a3 * (c2 + model.V3 * k) / (4.0 * model.R0 * math.cos(2.0 * math.pi / model.N))


# ------------------------------------------------------------ the equilibrium
@pytest.mark.parametrize("bending", BENDINGS)
@pytest.mark.parametrize("N", [6, 7, 12, 200])
@pytest.mark.parametrize("strain", [0.0, 0.05, 0.3, 0.9])
def test_circular_equilibrium_has_zero_reference_force(N, bending, strain):
    model = ModelParameters(N=N, J=0.7, bending=bending)
    r1, r2 = stability.circular_equilibrium(model, strain)
    assert r1 - r2 >= model.a3 > 0 and r2 > 0
    f = reference.forces(circle(model, strain), model, model.a2_at(strain))
    scale = 2.0 * max(model.V1, model.V2, model.V3) * model.a2_0  # a typical spring force
    assert np.max(np.abs(f)) < 1e-11 * scale


def test_circular_equilibrium_at_zero_strain_is_the_start():
    model = ModelParameters()
    assert stability.circular_equilibrium(model, 0.0) == pytest.approx(
        (model.R0 + model.a3, model.R0), rel=1e-14
    )


@pytest.mark.parametrize("strain", [1.0, 1.5, float("nan"), -1000.0])
def test_circular_equilibrium_refuses_crossed_or_impossible_states(strain):
    # s >= 1 makes a2 <= 0; a huge expansion (s = -1000) would put R1 < R2
    with pytest.raises(ParameterError, match="strain"):
        stability.circular_equilibrium(ModelParameters(), strain)


# ------------------------------------------------------ blocks and spectrum
@pytest.mark.parametrize("bending", BENDINGS)
@pytest.mark.parametrize("N", [6, 7, 12])
@pytest.mark.parametrize("strain", [0.02, 0.1, 0.4])
def test_mode_spectrum_equals_full_hessian_spectrum(N, bending, strain):
    model = ModelParameters(N=N, J=0.7, bending=bending)
    full = np.linalg.eigvalsh(full_hessian(model, strain))
    blocks = block_spectrum(model, strain)
    assert len(blocks) == len(full) == 4 * N  # multiplicities included
    np.testing.assert_allclose(blocks, full, rtol=0, atol=1e-9 * np.max(np.abs(full)))


@pytest.mark.parametrize("bending", BENDINGS)
def test_mode_spectrum_equals_full_hessian_spectrum_n200(bending):
    model = ModelParameters(N=200, J=0.05, bending=bending)
    full = np.linalg.eigvalsh(full_hessian(model, 0.09))
    np.testing.assert_allclose(
        block_spectrum(model, 0.09), full, rtol=0, atol=1e-9 * np.max(np.abs(full))
    )


@pytest.mark.parametrize("bending", BENDINGS)
def test_coupling_blocks_match_finite_differences(bending):
    model = ModelParameters(N=200, J=0.5, bending=bending)
    analytic = stability.coupling_blocks(model, 0.1)
    scale = np.max(np.abs(analytic))
    fd = stability.finite_difference_blocks(model, 0.1)
    np.testing.assert_allclose(fd, analytic, rtol=0, atol=1e-9 * scale)
    # H_{0,-m} = H_{0,m}^T, and the blocks reach |m| <= 3 (neighbor) or 2 (bond)
    np.testing.assert_allclose(analytic[::-1], np.swapaxes(analytic, 1, 2), atol=1e-13 * scale)
    reach = 3 if bending == "neighbor" else 2
    far = [abs(m) > reach for m in stability.OFFSETS]
    assert np.all(analytic[far] == 0.0)


@pytest.mark.parametrize(
    "bending, J, V1, V2", [("neighbor", 0.5, 50.0, 2.0), ("bond", 0.01, 50.0, 2.0),
                           ("bond", 0.01, 2.0, 50.0)]
)
def test_onset_from_finite_difference_blocks_agrees_to_1e6(bending, J, V1, V2):
    """Blocks from finite differences of reference.forces give the same s_c to < 1e-6.

    With the step 1e-6 R0 the truncation error moves the zigzag's s_c by 7e-7
    ("neighbor", 9e-6 relative) and the "bond" one by 7e-8: enough for 1e-6
    absolute, which is why the module uses the exact analytic blocks instead.
    """
    model = ModelParameters(N=200, J=J, V1=V1, V2=V2, bending=bending)
    prediction = stability.linear_onset(model)
    assert prediction.mode >= 2

    def lowest(strain):  # modes n >= 2 only: no zero modes there
        hessians = stability.fourier_sum(stability.finite_difference_blocks(model, strain), model.N)
        return float(np.min(np.linalg.eigvalsh(hessians[2:])))

    s = prediction.onset_strain
    fd_onset = brentq(lowest, 0.9 * s, 1.1 * s, xtol=1e-12)
    assert abs(fd_onset - s) < 1e-6


@pytest.mark.parametrize("N", [12, 13])
def test_mode_hessians_are_hermitian_and_real_where_they_must_be(N):
    model = ModelParameters(N=N, J=0.3, bending="bond")
    h = stability.mode_hessians(model, 0.2)
    assert h.shape == (N // 2 + 1, 4, 4)
    np.testing.assert_array_equal(h, np.conj(np.swapaxes(h, 1, 2)))
    assert np.all(h[0].imag == 0)
    if N % 2 == 0:
        assert np.all(h[-1].imag == 0)  # the zigzag block is real
    else:
        assert np.max(np.abs(h[-1].imag)) > 1e-3  # (N-1)/2 is a complex mode
    # the mirror phases make every block real
    d = stability.MIRROR_PHASES
    transformed = np.conj(d)[:, None] * h * d[None, :]
    assert np.max(np.abs(transformed.imag)) < 1e-13 * np.max(np.abs(h))


# ----------------------------------------------------------------- zero modes
@pytest.mark.parametrize("bending", BENDINGS)
def test_zero_modes_are_exact_and_only_they_are_excluded(bending):
    model = ModelParameters(N=40, J=0.5, bending=bending)
    strain = 0.05
    h = stability.mode_hessians(model, strain)
    scale = np.max(np.abs(h))
    values = stability.mode_eigenvalues(model, strain)
    for n in (0, 1):
        v = stability.zero_mode_vector(model, strain, n)
        assert np.linalg.norm(h[n] @ v) < 1e-12 * scale
        full = np.linalg.eigvalsh(h[n])
        kept = np.delete(full, np.argmin(np.abs(full)))
        np.testing.assert_allclose(values[n, :3], kept, atol=1e-12 * scale)
        assert np.isnan(values[n, 3])
        assert np.min(np.abs(kept)) > 1e6 * np.min(np.abs(full))
    assert stability.zero_mode_vector(model, strain, 2) is None
    np.testing.assert_allclose(values[2:], np.linalg.eigvalsh(h[2:]), atol=1e-12 * scale)
    np.testing.assert_array_equal(stability.dispersion(model, strain), values[:, 0])


def test_three_zero_modes_in_the_full_spectrum():
    model = ModelParameters(N=12, J=0.5, bending="bond")
    spectrum = block_spectrum(model, 0.1)
    scale = np.max(np.abs(spectrum))
    assert np.sum(np.abs(spectrum) < 1e-12 * scale) == 3  # rotation + two translations
    assert np.sum(np.isnan(stability.mode_eigenvalues(model, 0.1))) == 2  # one per n = 0, 1


# ------------------------------------------------------------------ the zigzag
def test_neighbor_bending_gives_the_radial_zigzag_no_stiffness():
    J = 0.5
    hessians = {
        b: stability.mode_hessians(ModelParameters(N=200, J=J, bending=b), 0.05, ("bending",))[-1]
        for b in BENDINGS
    }
    a1 = ModelParameters(N=200).a1
    # "neighbor": t_i ~ r_{i+1} - r_{i-1} joins the other sublattice; moving the
    # two sublattices radially apart only dilates each N/2-gon: no bending cost
    assert np.max(np.abs(hessians["neighbor"][0])) < 1e-12 * J / a1**2
    # "bond": the zigzag bends every bond, stiffness ~ 16 J / a1^2
    assert hessians["bond"][0, 0].real > J / a1**2


def test_neighbor_bending_energy_is_blind_to_a_finite_zigzag():
    model = ModelParameters(N=20, J=0.5, bending="neighbor")
    x = circle(model, 0.0)
    radial = x / np.linalg.norm(x, axis=1)[:, None]
    zigzag = 0.1 * radial * ((-1.0) ** np.arange(2 * model.N))[:, None]
    terms = [reference.energy_terms(y, model, model.a2_0)["bending"] for y in (x, x + zigzag)]
    assert terms[1] == pytest.approx(terms[0], rel=1e-13)
    bond = ModelParameters(N=20, J=0.5, bending="bond")
    assert reference.energy_terms(x + zigzag, bond, bond.a2_0)["bending"] > terms[0] + 0.02


def test_zigzag_is_much_softer_under_neighbor_than_bond():
    low = {b: stability.dispersion(ModelParameters(N=200, J=0.5, bending=b), 0.05)[-1]
           for b in BENDINGS}
    assert 0 < low["neighbor"] < 1e-3 * low["bond"]


# ------------------------------------------------------------------ the onset
@pytest.mark.parametrize(
    "N, J, V1, V2, bending",
    [(200, 0.5, 50.0, 2.0, "neighbor"), (200, 0.5, 2.0, 50.0, "neighbor"),
     (200, 10.0, 50.0, 2.0, "neighbor"), (600, 0.01, 50.0, 2.0, "neighbor"),
     (200, 0.0, 50.0, 2.0, "bond"), (10_000, 0.5, 50.0, 2.0, "neighbor")],
)
def test_zigzag_onset_has_a_closed_form(N, J, V1, V2, bending):
    """s_c = a3 (4 sin^2(pi/N) + V3 (1/V1 + 1/V2)) / (4 R0 cos(2 pi/N)), n_c = N/2."""
    model = ModelParameters(N=N, J=J, V1=V1, V2=V2, bending=bending)
    prediction = stability.linear_onset(model)
    assert prediction.mode == N // 2
    assert prediction.onset_strain == pytest.approx(neighbor_closed_form(model), rel=1e-9)
    assert prediction.polarization[1] < 1e-20 and prediction.polarization[3] < 1e-20  # radial


def test_onset_is_the_first_zero_crossing():
    model = ModelParameters(N=200, J=0.01, bending="bond")
    p = stability.linear_onset(model)
    s = p.onset_strain
    assert 0 < s < 0.99 and 2 <= p.mode <= 100
    scale = np.max(np.abs(stability.coupling_blocks(model, s)))
    assert abs(np.nanmin(stability.dispersion(model, s))) < 1e-10 * scale
    assert np.nanmin(stability.dispersion(model, s * (1 - 1e-6))) > 0
    assert stability.dispersion(model, s * (1 + 1e-6))[p.mode] < 0
    for strain in np.linspace(0.01, 0.999, 25) * s:  # stable all the way up
        assert np.nanmin(stability.dispersion(model, strain)) > 0
    assert p.radii == stability.circular_equilibrium(model, s)
    assert p.wavelength == pytest.approx(2 * math.pi * p.radii[0] / p.mode)
    assert sum(p.polarization) == pytest.approx(1.0)


def test_no_onset_below_max_strain():
    stiff = stability.linear_onset(ModelParameters(N=200, J=0.5, bending="bond"))
    assert (stiff.onset_strain, stiff.mode) == (None, None)
    early = stability.linear_onset(ModelParameters(N=200, bending="neighbor"), max_strain=0.05)
    assert early.as_json() == {"onset_strain": None, "mode": None}


@pytest.mark.parametrize("max_strain", [0.0, 1.0, -0.1])
def test_linear_onset_refuses_bad_max_strain(max_strain):
    with pytest.raises(ParameterError, match="max_strain"):
        stability.linear_onset(ModelParameters(), max_strain)


def test_onset_map_and_power_law():
    model = ModelParameters(N=200, bending="bond")
    predictions = stability.onset_map(model, [1e-4, 1e-3])
    assert [p.model.J for p in predictions] == [1e-4, 1e-3]
    assert predictions[0].onset_strain < predictions[1].onset_strain
    beta, prefactor = stability.power_law_exponent([1.0, 2.0, 4.0], [3.0, 12.0, 48.0])
    assert (beta, prefactor) == pytest.approx((2.0, 3.0))
    with pytest.raises(ParameterError, match="J"):
        stability.with_J(model, -1.0)


# -------------------------------------------------------------------- the CLI
def system_file(tmp_path, **model):
    model = {"V3": 30.0, **model}  # the Fig. 5 rungs (the default system's are V3 = 1)
    lines = ["[model]"] + [f"{k} = {v!r}" if isinstance(v, str) else f"{k} = {v}"
                           for k, v in model.items()]
    lines += ["[protocol]", "max_strain = 0.2"]
    path = tmp_path / "system.toml"
    path.write_text("\n".join(lines).replace("'", '"') + "\n")
    return str(path)


def test_cli_json_is_exactly_onset_and_mode(tmp_path, capsys):
    path = system_file(tmp_path, N=200, J=0.5, bending="neighbor")
    assert cli.main(["stability", path, "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"onset_strain", "mode"}
    assert out["mode"] == 100
    assert out["onset_strain"] == pytest.approx(0.0780434441, rel=1e-9)


def test_cli_reports_no_onset_as_null(tmp_path, capsys):
    path = system_file(tmp_path, N=100, J=0.5, bending="bond")
    assert cli.main(["stability", path, "--json"]) == 0
    assert json.loads(capsys.readouterr().out) == {"onset_strain": None, "mode": None}


def test_cli_text_plots_and_J_values(tmp_path, capsys):
    path = system_file(tmp_path, N=60, J=0.5, bending="neighbor")
    figure = str(tmp_path / "maps.png")
    assert cli.main(["stability", path, "--plot", figure, "--J-values", "0.1", "1"]) == 0
    out = capsys.readouterr().out
    assert "s_c = 0.07" in out and "n_c = 30" in out and "J=0.1 " in out
    assert (tmp_path / "maps.png").stat().st_size > 0
    assert (tmp_path / "maps_J.png").stat().st_size > 0
    assert cli.main(["stability", path, "--json", "--J-values", "0.1", "1"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [row["J"] for row in rows] == [0.1, 1.0] and all(row["mode"] == 30 for row in rows)
    assert cli.main(["stability", path, "--json", "--J-values", "0.1,1"]) == 0  # commas too
    assert json.loads(capsys.readouterr().out) == rows


def test_cli_without_system_uses_defaults(capsys):
    assert cli.main(["stability", "--json"]) == 0
    assert set(json.loads(capsys.readouterr().out)) == {"onset_strain", "mode"}


@pytest.mark.parametrize(
    "argv, message",
    [(["--J-values", "0.1,abc"], "--J-values"), (["--J-values", "-1"], "--J-values"),
     (["/nonexistent/system.toml"], "no such system file")],
)
def test_cli_user_errors_are_one_line(argv, message, capsys):
    assert cli.main(["stability", *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_cli_max_strain_overrides_the_system(tmp_path, capsys):
    path = system_file(tmp_path, N=200, J=0.5, bending="neighbor")  # onset 0.0780 < 0.2
    assert cli.main(["stability", path, "--json", "--max-strain", "0.05"]) == 0
    assert json.loads(capsys.readouterr().out) == {"onset_strain": None, "mode": None}
    assert cli.main(["stability", path, "--json", "--max-strain", "0.1"]) == 0
    expected = stability.linear_onset(ModelParameters(N=200, J=0.5, bending="neighbor"), 0.1)
    assert json.loads(capsys.readouterr().out) == expected.as_json()
    assert cli.main(["stability", path, "--max-strain", "1.5"]) == 2
    assert "protocol.max_strain" in capsys.readouterr().err


def test_cli_plot_into_a_missing_folder(tmp_path, capsys):
    path = system_file(tmp_path, N=60, J=0.5, bending="neighbor")
    figure = tmp_path / "not" / "yet" / "maps"
    assert cli.main(["stability", path, "--plot", str(figure)]) == 0
    assert f"wrote {figure}.png" in capsys.readouterr().out  # .png appended without a suffix
    assert (tmp_path / "not" / "yet" / "maps.png").read_bytes()[:4] == b"\x89PNG"


def test_plots_live_apart_from_the_theory():
    """stability and metrology compute; their figures and commands live in plots/ and cli/."""
    import mdwrinkle.theory.metrology as metrology
    from mdwrinkle.plots import metrology as metrology_plots
    from mdwrinkle.plots import stability as stability_plots

    for module, names in ((stability, ("plot_dispersion", "plot_onset_map", "add_cli")),
                          (metrology, ("plot_fit", "add_cli", "run_cli"))):
        assert not [n for n in names if hasattr(module, n)], module.__name__
    assert callable(stability_plots.plot_dispersion) and callable(metrology_plots.plot_fit)

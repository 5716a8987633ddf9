"""The figures of a run folder: spectrogram.png and rings.gif, and ``mdwrinkle plot``.

Real (small) runs are made into tmp_path on the Reference platform: one where
nothing happens and one with a first generation and a breakdown.
"""

import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from helpers.scenarios import TINY, one_line, run_cli
from runs import write_system
from mdwrinkle.cli import main
from mdwrinkle.errors import ParameterError
from mdwrinkle.runner.files import read_observables
from mdwrinkle.config.schema import system_from_dict
from mdwrinkle.plots import plot_run
from mdwrinkle.plots.animation import MAX_FRAMES, choose_frames, common_magnification
from mdwrinkle.plots.run import (
    FRAME_STRAIN_FILE, frame_strains, onset_threshold, plot_animation, read_events, read_frames, read_summary,
)
from mdwrinkle.plots.spectrogram import spectrogram_array
from mdwrinkle.runner.shrink_run import run_shrink
from mdwrinkle.detect.spectra import radial_displacement

#: Circle stable up to max_strain (helpers.systems.SMALL): no event, 7 frames.
QUIET = {
    "model": {"N": 24, "R0": 3.0, "J": 0.5},
    "protocol": {"delta": 1e-3, "max_strain": 0.03, "report_every": 4, "trajectory_every": 5,
                 "checkpoint_every": 7, "platform": "Reference"},
}

#: The literal model at N = 32 (R0 = 15): linear onset s_c = 0.080 (n = 16); the run leaves
#: the circle near s = 0.09 and the chains cross at once (first generation and breakdown).
#: trajectory_every = 3 is not a multiple of report_every = 2, so that the frame strains
#: cannot be read off the observables rows one to one.
EVENTFUL = {
    "model": {"N": 32, "R0": 15.0, "J": 0.5},
    "protocol": {"delta": 1e-3, "max_strain": 0.12, "report_every": 2, "trajectory_every": 3,
                 "checkpoint_every": 1000, "platform": "Reference"},
}


@pytest.fixture(scope="module")
def quiet_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("quiet")
    run_shrink(system_from_dict(QUIET), folder)
    plot_run(folder)
    return folder


@pytest.fixture(scope="module")
def eventful_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("eventful")
    run_shrink(system_from_dict(EVENTFUL), folder)
    plot_run(folder)
    return folder


def n_frames(path) -> int:
    with Image.open(path) as image:
        return image.n_frames


def dcd_frames(folder) -> int:
    return len(read_frames(folder))


def test_eventful_run_has_events(eventful_run):
    """The test system does what its comment says (else the event tests below test nothing)."""
    events = read_events(eventful_run)
    assert "first_generation" in events and "breakdown" in events
    assert "mode" in events["first_generation"]


@pytest.mark.parametrize("run", ["quiet_run", "eventful_run"])
def test_every_run_gets_a_spectrogram_and_an_animation(run, request):
    folder = request.getfixturevalue(run)
    plots = folder / "plots"
    with Image.open(plots / "spectrogram.png") as image:
        assert image.format == "PNG" and min(image.size) > 300
    with Image.open(plots / "rings.gif") as image:
        assert image.format == "GIF"
    assert n_frames(plots / "rings.gif") == min(MAX_FRAMES, dcd_frames(folder))
    assert (plots / "rings.gif").stat().st_size < 3e6


def test_animation_caps_its_frames(eventful_run, tmp_path):
    total = dcd_frames(eventful_run)
    assert total > 12
    written = plot_animation(eventful_run, tmp_path / "capped.gif", cap=12)
    assert len(written) == 12 == n_frames(tmp_path / "capped.gif")


def test_choose_frames_spreads_evenly_and_keeps_requested_frames():
    chosen = choose_frames(500, cap=120, keep=[7, 333])
    assert len(chosen) == 120 and np.all(np.diff(chosen) > 0)
    assert chosen[0] == 0 and chosen[-1] == 499 and 7 in chosen and 333 in chosen
    np.testing.assert_array_equal(choose_frames(30, cap=120), np.arange(30))


def test_spectrogram_array_is_log10_of_the_recorded_spectra(eventful_run):
    with np.load(eventful_run / "spectra.npz") as data:
        strain, mode, outer = data["strain"], data["mode"], data["outer"]
    spectrogram = spectrogram_array(strain, mode, outer)
    np.testing.assert_array_equal(spectrogram.mode, mode[2:])
    np.testing.assert_array_equal(spectrogram.strain, strain)
    shape = outer[:, 2:].T
    positive = shape > 0
    assert positive.mean() > 0.9
    np.testing.assert_array_equal(spectrogram.log_power[positive], np.log10(shape[positive]))
    assert spectrogram.floor == shape[positive].min()


def test_spectrogram_array_clips_zero_powers_to_a_floor():
    power = np.zeros((1, 7))
    power[0, 3] = 1e-12
    spectrogram = spectrogram_array(np.array([0.0]), np.arange(7), power)
    assert spectrogram.log_power.shape == (5, 1)
    assert spectrogram.floor == 1e-12
    np.testing.assert_array_equal(spectrogram.log_power[:, 0], [-12.0] * 5)
    everything_zero = spectrogram_array(np.array([0.0, 0.1]), np.arange(7), np.zeros((2, 7)))
    assert np.all(np.isfinite(everything_zero.log_power))
    explicit = spectrogram_array(np.array([0.0]), np.arange(7), power, floor=1e-20)
    np.testing.assert_array_equal(explicit.log_power[:, 0], [-20.0, -12.0, -20.0, -20.0, -20.0])


def test_spectrogram_of_one_zero_row_without_events(quiet_run, tmp_path):
    """A run folder cut to one spectrum of zero power and no events still plots."""
    folder = tmp_path / "one_row"
    shutil.copytree(quiet_run, folder)
    with np.load(folder / "spectra.npz") as data:
        mode = data["mode"]
    np.savez(folder / "spectra.npz", mode=mode, strain=np.array([0.0]),
             outer=np.zeros((1, len(mode))), inner=np.zeros((1, len(mode))))
    summary = read_summary(folder)
    summary["events"] = {}
    (folder / "summary.json").write_text(json.dumps(summary))
    shutil.rmtree(folder / "plots")
    plot_run(folder)
    with Image.open(folder / "plots" / "spectrogram.png") as image:
        assert image.format == "PNG"


def test_frame_strains_label_the_right_frames(eventful_run, tmp_path):
    """Frames at an event and the last frame are those states (final_state.npz, double
    precision; the DCD is float32 Angstrom, so 1e-5 nm)."""
    strains = frame_strains(eventful_run)
    frames = read_frames(eventful_run)
    assert len(strains) == len(frames) and np.all(np.diff(strains) > 0)
    with np.load(eventful_run / "final_state.npz") as final:
        for name, event in read_events(eventful_run).items():
            if f"{name}_positions" not in final.files or event.get("relaxation") == "diverged":
                continue
            at = np.flatnonzero(np.isclose(strains, event["strain"], rtol=0, atol=1e-12))
            assert len(at) == 1, name
            np.testing.assert_allclose(frames[at[0]], final[f"{name}_positions"], atol=1e-5)
        last = np.isclose(strains, float(final["strain"]), rtol=0, atol=1e-12)
        if last.any():
            np.testing.assert_allclose(frames[np.flatnonzero(last)[0]], final["positions"], atol=1e-5)
    # the reconstruction from observables.csv agrees with a stored per-frame file, if any
    folder = tmp_path / "copy"
    shutil.copytree(eventful_run, folder)
    (folder / FRAME_STRAIN_FILE).unlink(missing_ok=True)
    np.testing.assert_allclose(frame_strains(folder), strains, rtol=0, atol=1e-12)
    obs = read_observables(folder / "observables.csv")
    assert not set(np.round(strains, 9)) <= set(np.round(obs["strain"], 9))  # not just a lookup


def test_magnification_follows_the_amplitude_and_each_frame_states_it(eventful_run, tmp_path):
    from mdwrinkle.plots.animation import SHOWN_FRACTION, SMALLEST_SHOWN, factor_text

    frames = read_frames(eventful_run)
    n = frames.shape[1] // 2
    factors, labels, largest = {}, {}, {}

    def record(k, drawn, label):
        chain = frames[k][:n]
        u, radius = radial_displacement(chain)
        shown = np.linalg.norm(drawn[0] - chain.mean(axis=0), axis=1) - radius
        factors[k] = float(shown @ u / (u @ u))  # least squares: shown = f u
        np.testing.assert_allclose(shown, factors[k] * u, rtol=0, atol=1e-9 * radius)
        labels[k] = label
        guard = min(0.9 * r / -v.min() for v, r in (radial_displacement(c) for c in (chain, frames[k][n:]))
                    if v.min() < 0)
        largest[k] = (float(np.max(np.abs(u))), radius, guard)

    written = plot_animation(eventful_run, tmp_path / "rings.gif", on_frame=record)
    assert len(written) == len(frames) and sorted(factors) == list(range(len(frames)))
    np.testing.assert_allclose([factors[k] for k in range(len(frames))], written, rtol=1e-6)
    for k, factor in enumerate(written):
        assert factor_text(factor) in labels[k] and "s = " in labels[k]  # stated in the frame
        u_max, radius, guard = largest[k]
        # never more than SHOWN_FRACTION of the radius drawn; round-off never magnified;
        # never inside out
        assert factor * u_max <= SHOWN_FRACTION * radius * (1 + 1e-9)
        assert factor <= SHOWN_FRACTION / SMALLEST_SHOWN * (1 + 1e-9)
        assert factor <= max(1.0, guard) * (1 + 1e-9)
        # follows the amplitude: the largest displacement drawn as 0.4 to 1 times the
        # fraction, unless round-off (below SMALLEST_SHOWN) or the inside-out guard set it
        if u_max > SMALLEST_SHOWN * radius and factor < guard * (1 - 1e-9) and factor > 1:
            assert factor * u_max >= 0.4 * SHOWN_FRACTION * radius * (1 - 1e-9)
    # a frame of larger amplitude is drawn with a smaller factor: the factor follows it
    amplitudes = np.array([largest[k][0] for k in range(len(frames))])
    grown, flat = int(np.argmax(amplitudes)), int(np.argmin(amplitudes))
    assert written[grown] < written[flat]
    assert len(set(written)) > 2


def test_each_frame_has_a_strain_and_event_caption(eventful_run, tmp_path):
    from mdwrinkle.plots.animation import event_caption

    events = sorted(read_events(eventful_run).items(), key=lambda item: item[1]["strain"])
    first = events[0][1]
    before, _ = event_caption(first["strain"] - 1e-3, events)
    assert "no event yet" in before and f"s = {first['strain']:.4f}" in before
    at, _ = event_caption(first["strain"], events)
    assert events[0][0].replace("_", " ") in at and f"n = {first['mode']}" in at
    last, _ = event_caption(events[-1][1]["strain"] + 1.0, events)
    assert events[-1][0].replace("_", " ") in last


def test_common_magnification_does_not_blow_up_round_off():
    ring = np.stack([np.cos(np.linspace(0, 2 * np.pi, 24, endpoint=False)),
                     np.sin(np.linspace(0, 2 * np.pi, 24, endpoint=False))], axis=1) * 3.0
    noisy = ring * (1 + 1e-12 * np.cos(5 * np.arange(24)))[:, None]
    assert common_magnification([noisy], smallest_shown=0.003) == pytest.approx(0.08 * 3.0 / 0.003)
    assert common_magnification([ring * (1 + 0.5 * np.cos(2 * np.arange(24)))[:, None]]) == 1.0
    # a frame with a deep inward displacement (breakdown) lowers the factor: no radius < R/10
    dent = ring.copy()
    dent[0] *= 0.5  # u_0 = -1.5 + 1.5/24 about the mean radius
    u, radius = radial_displacement(dent)
    factor = common_magnification([noisy], smallest_shown=0.003, every_chain=[dent])
    assert factor == pytest.approx(0.9 * radius / -u.min())
    assert np.all(radius + factor * u >= 0.1 * radius - 1e-12)


def test_plot_command_draws_an_existing_run(quiet_run, tmp_path, capsys):
    folder = tmp_path / "again"
    shutil.copytree(quiet_run, folder)
    shutil.rmtree(folder / "plots")
    assert main(["plot", str(folder)]) == 0
    assert {"spectrogram.png", "rings.gif"} <= {p.name for p in (folder / "plots").iterdir()}
    assert "spectrogram.png" in capsys.readouterr().out


def test_plot_command_refuses_a_folder_without_a_summary(tmp_path, capsys):
    empty = tmp_path / "not_a_run"
    empty.mkdir()
    assert main(["plot", str(empty)]) != 0
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(empty) in err and "summary.json" in err
    with pytest.raises(ParameterError, match="summary.json"):
        read_summary(empty)


def test_run_command_draws_the_spectrogram_and_the_animation(tmp_path):
    path = tmp_path / "quiet.toml"
    path.write_text("".join(f"[{section}]\n" + "".join(f"{k} = {json.dumps(v)}\n" for k, v in values.items())
                            for section, values in QUIET.items()))
    assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    plots = tmp_path / "run" / "plots"
    assert (plots / "spectrogram.png").is_file() and (plots / "rings.gif").is_file()


# --- the figures of a run folder: returned, complete and inside their canvas ----------------

def inside_canvas(fig) -> list[str]:
    """Titles, axis labels, texts and legends of ``fig`` that stick out of its canvas."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    artists = [fig._suptitle, *fig.legends, *fig.texts]
    for ax in fig.axes:
        artists += [ax.title, ax.get_legend(), *ax.texts]
        if ax.axison:
            artists += [ax.xaxis.label, ax.yaxis.label]
    box, out = fig.bbox, []
    for artist in artists:
        if artist is None or not artist.get_visible() or (hasattr(artist, "get_text") and not artist.get_text()):
            continue
        extent = artist.get_window_extent(renderer)
        if extent.x0 < box.x0 - 1 or extent.x1 > box.x1 + 1 or extent.y0 < box.y0 - 1 or extent.y1 > box.y1 + 1:
            out.append(artist.get_text() if hasattr(artist, "get_text") else "legend")
    return out


def test_rings_figure_has_one_panel_per_state_each_with_its_factor(eventful_run, tmp_path):
    from matplotlib.figure import Figure

    from mdwrinkle.plots.run import magnification, plot_rings, ring_panels

    fig = plot_rings(eventful_run, tmp_path / "rings.png")
    assert isinstance(fig, Figure) and (tmp_path / "rings.png").is_file()
    panels = ring_panels(eventful_run)
    axes = [ax for ax in fig.axes if ax.get_title()]
    assert len(axes) == len(panels)
    # no two panels draw the same state
    for i in range(len(panels)):
        for j in range(i):
            assert not np.array_equal(panels[i][1], panels[j][1])
    with np.load(eventful_run / "final_state.npz") as data:
        final = data["positions"]
        events = read_events(eventful_run)
        shown = [name for name in events if f"{name}_positions" in data.files]
    # every event with saved rings is a panel, and the final state is one (its own or the last event's)
    assert len(panels) in (len(shown), len(shown) + 1)
    assert any(np.array_equal(p, final) for _, p in panels) and "final state" in panels[-1][0]
    for ax, (_, positions) in zip(axes, panels):
        assert f"x {magnification(positions):.3g}" in ax.get_title()
    assert inside_canvas(fig) == []


def test_observables_figure_shows_every_term_and_s_c(eventful_run):
    from mdwrinkle.plots.run import ENERGY_STYLE, plot_observables

    fig = plot_observables(eventful_run)
    top = fig.axes[0]
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert all(label in labels for label, _, _ in ENERGY_STYLE.values())
    onset = read_summary(eventful_run)["linear_stability"]["onset_strain"]
    assert any(f"s_c = {onset:.4f}" in label for label in labels)
    assert all(any(name.replace("_", " ") in label for label in labels) for name in read_events(eventful_run))
    # each term is drawn with its own colour and style, and has points on the axes' scale
    # (a term that stays at zero included: the scale is linear near zero)
    styles = {(line.get_color(), line.get_linestyle()) for line in top.get_lines()[:len(ENERGY_STYLE)]}
    assert len(styles) == len(ENERGY_STYLE)
    low, high = top.get_ylim()
    for line in top.get_lines()[:len(ENERGY_STYLE)]:
        y = np.asarray(line.get_ydata(), float)
        assert np.any((y >= low) & (y <= high)), line.get_label()
    assert inside_canvas(fig) == []


def test_spectra_figure_labels_its_lines_and_states_the_normalization(eventful_run):
    from mdwrinkle.plots.run import plot_spectra

    fig = plot_spectra(eventful_run)
    mode = read_events(eventful_run)["first_generation"]["mode"]
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert f"detected mode n = {mode}" in labels
    assert any(label.startswith("onset threshold") for label in labels)
    assert "A^2/4" in fig._suptitle.get_text()
    assert inside_canvas(fig) == []


def test_spectrogram_title_names_the_protocol_and_its_rate(eventful_run, tmp_path):
    from mdwrinkle.plots.run import plot_spectrogram_of

    fig = plot_spectrogram_of(eventful_run, tmp_path / "s.png")
    title = fig._suptitle.get_text()
    protocol = read_summary(eventful_run)["parameters"]["protocol"]
    assert "quasi-static" in title and f"delta = {protocol['delta']:g}" in title
    finite = json.loads(json.dumps(read_summary(eventful_run)))
    finite["parameters"]["protocol"].update(kind="finite_rate", rate=2e-4, scheme="auto", dt=0.0)
    from mdwrinkle.plots.run import protocol_title

    assert "finite rate 0.0002" in protocol_title(finite)


def test_dispersion_plot_draws_on_a_given_axes_with_readable_ticks():
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from mdwrinkle.config.schema import ModelParameters
    from mdwrinkle.plots.stability import MAX_DECADE_TICKS, plot_dispersion

    fig = Figure()
    ax = fig.subplots()
    assert plot_dispersion(ModelParameters(N=60, J=0.01, V3=1.0, bending="bond"), [0.0, 0.05], ax=ax) is fig
    ticks = ax.get_yticks()
    assert 0.0 in ticks and len(ticks) <= 2 * MAX_DECADE_TICKS + 1
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in ax.get_yticklabels() if t.get_text()]
    assert all(not a.overlaps(b) for i, a in enumerate(boxes) for b in boxes[:i])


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


def test_a_killed_plot_keeps_the_old_figure(tmp_path, monkeypatch):
    """Scenario 'a killed `mdwrinkle plot` leaves rings.gif at 0 bytes'."""
    from mdwrinkle.plots import run as plots_run
    from mdwrinkle.runner.folder import RunFolder

    folder = tmp_path / "run"
    run_shrink(system_from_dict(TINY), folder)
    RunFolder(folder).figures_folder()  # a figure of the run's, named in its manifest
    RunFolder(folder).claim(["plots/rings.gif"])[0].write_bytes(b"GIF89a the old animation")

    def killed_midway(run_folder, out):
        Path(out).write_bytes(b"")  # what a writer leaves when it is killed
        raise KeyboardInterrupt

    monkeypatch.setattr(plots_run, "FIGURES", {"rings.gif": killed_midway})
    with pytest.raises(KeyboardInterrupt):
        plots_run.plot_run(folder)
    assert os.listdir(folder / "plots") == ["rings.gif"]
    assert (folder / "plots" / "rings.gif").read_bytes() == b"GIF89a the old animation"


def test_plot_of_a_header_only_observables_file_is_one_line(tmp_path, capsys):
    folder = tmp_path / "run"
    run_shrink(system_from_dict(TINY), folder)
    observables = folder / "observables.csv"
    observables.write_text("".join(observables.read_text().splitlines(keepends=True)[:2]))
    status, _, err = run_cli(["plot", folder], capsys)
    assert status == 2 and "holds no rows" in one_line(err)


#: A run of two report rows: the circle stays stable (helpers.systems.SMALL).
TWO_ROWS = {"model": {"N": 24, "R0": 3.0, "J": 0.5},
        "protocol": {"delta": 1e-3, "max_strain": 0.004, "report_every": 2, "trajectory_every": 2,
                     "checkpoint_every": 100, "platform": "Reference"}}


def test_results_are_written_before_the_plots_and_no_gif_keeps_the_others(tmp_path, monkeypatch):
    import mdwrinkle.plots

    path = write_system(system_from_dict(TWO_ROWS), tmp_path / "tiny.toml")
    folder = tmp_path / "run"
    seen = {}
    draw = mdwrinkle.plots.plot_run

    def plot_run(out, **options):
        seen.update({name: (folder / name).is_file() for name in ("summary.json", "final_state.npz")})
        return draw(out, **options)

    monkeypatch.setattr(mdwrinkle.plots, "plot_run", plot_run)
    assert main(["run", str(path), "--out", str(folder), "--quiet", "--no-gif"]) == 0
    assert seen["summary.json"] and seen["final_state.npz"]
    made = {p.name for p in (folder / "plots").iterdir()}
    assert "rings.gif" not in made and {"spectrogram.png", "rings.png", "observables.png"} <= made


# --- every figure of a run, the new ones, log-log sweeps -------------------------

def test_plot_command_writes_every_figure_of_a_tiny_run(tmp_path, capsys):
    from mdwrinkle.plots.run import FIGURES

    folder = tmp_path / "tiny"
    run_shrink(system_from_dict(TINY), folder)
    assert main(["plot", str(folder)]) == 0
    for name in FIGURES:
        path = folder / "plots" / name
        assert path.is_file() and path.stat().st_size > 0, name
        with Image.open(path) as image:
            assert image.format == ("GIF" if name.endswith(".gif") else "PNG"), name
    assert {"inner_spectrogram.png", "dispersion.png"} <= set(FIGURES)
    assert sorted(read_summary(folder)["plots"]) == sorted(f"plots/{name}" for name in FIGURES)
    # a run without an onset: the dispersion at protocol.max_strain, every legend entry named
    from mdwrinkle.plots.run import plot_dispersion_of

    legend = [t.get_text() for t in plot_dispersion_of(folder).axes[0].get_legend().get_texts()]
    assert legend and legend[0].startswith("protocol.max_strain (no onset)")
    assert not any(text.startswith("_") or "first generation" in text for text in legend)


def test_dispersion_figure_marks_n_c_at_the_onset(eventful_run):
    from mdwrinkle.plots.run import plot_dispersion_of

    fig = plot_dispersion_of(eventful_run)
    ax = fig.axes[0]
    prediction = read_summary(eventful_run)["linear_stability"]
    labels = [line.get_label() for line in ax.get_lines()]
    assert any(f"n_c = {prediction['mode']}" in label for label in labels)
    assert any(label.startswith("linear onset s_c") and f"{prediction['onset_strain']:.4g}" in label
               for label in labels)
    # the curve at s_c touches zero at n_c: its lowest value there is ~0, none below it
    curve = next(line for line in ax.get_lines() if line.get_label().startswith("linear onset"))
    modes, values = np.asarray(curve.get_xdata()), np.asarray(curve.get_ydata())
    at = values[modes == prediction["mode"]][0]
    assert abs(at) <= 1e-6 * np.max(np.abs(values)) and values.min() >= -1e-6 * np.max(np.abs(values))
    assert inside_canvas(fig) == []
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert not any(text.startswith("_") or "_child" in text for text in legend)


def test_inner_spectrogram_is_the_inner_chain(eventful_run):
    from mdwrinkle.plots.run import plot_inner_spectrogram

    fig = plot_inner_spectrogram(eventful_run)
    with np.load(eventful_run / "spectra.npz") as data:
        inner = spectrogram_array(data["strain"], data["mode"], data["inner"]).log_power
        outer = spectrogram_array(data["strain"], data["mode"], data["outer"]).log_power
    mesh = next(c for ax in fig.axes for c in ax.collections if hasattr(c, "get_array"))
    drawn = np.sort(np.asarray(mesh.get_array()).ravel())
    np.testing.assert_allclose(drawn, np.sort(inner.ravel()))
    assert not np.allclose(drawn, np.sort(outer.ravel()))  # not the outer chain's
    assert "inner" in fig._suptitle.get_text()


def test_rings_panels_share_one_length_scale_with_scale_bars(eventful_run):
    from mdwrinkle.plots.run import plot_rings

    fig = plot_rings(eventful_run)
    axes = [ax for ax in fig.axes if ax.get_title()]
    assert len(axes) >= 2
    assert len({ax.get_xlim() for ax in axes}) == 1 and len({ax.get_ylim() for ax in axes}) == 1
    for ax in axes:
        texts = [t.get_text() for t in ax.texts]
        assert any(t.startswith("u = ") and "drawn x" in t for t in texts)
        assert sum(t.startswith("length ") for t in texts) == 1
    # the true-length bar is the same in every panel
    assert len({next(t.get_text() for t in ax.texts if t.get_text().startswith("length")) for ax in axes}) == 1
    assert inside_canvas(fig) == []


def sweep_rows(J_values, exponent=0.5):
    return [{"model.J": J, "linear_onset_strain": 0.9 * J ** exponent, "first_strain": J ** exponent,
             "first_mode": 12, "second_strain": None, "breakdown_strain": None} for J in J_values]


def test_sweep_is_log_log_with_the_fitted_power_law_when_positive(tmp_path):
    from mdwrinkle.plots.sweep import log_log, plot_sweep

    rows = sweep_rows([0.005, 0.01, 0.02], exponent=0.37)
    assert log_log(rows, "model.J")
    (ax,) = plot_sweep(rows, "model.J", tmp_path / "s.png", keys=["model.J"]).axes
    assert ax.get_xscale() == "log" and ax.get_yscale() == "log"
    fits = [line.get_label() for line in ax.get_lines() if line.get_label().startswith("fit")]
    assert len(fits) == 2 and all("model.J^0.370" in label for label in fits)
    # a key with zero or a negative value: not log-log
    for J in (0.0, -0.01):
        rows = sweep_rows([0.005, 0.01]) + [dict(sweep_rows([1.0])[0], **{"model.J": J})]
        assert not log_log(rows, "model.J")
        (ax,) = plot_sweep(rows, "model.J", keys=["model.J"]).axes
        assert ax.get_yscale() == "linear"
        assert not any(line.get_label().startswith("fit") for line in ax.get_lines())


def test_log_ticks_are_few_and_labelled_plainly():
    from mdwrinkle.plots.figure import log_ticks, power_of_ten

    assert log_ticks([0.005, 0.01, 0.02]) == [0.005, 0.01, 0.02]
    many = log_ticks(np.geomspace(1e-3, 10, 30))
    assert 3 <= len(many) <= 6 and all(1e-3 <= t <= 10 for t in many)
    assert power_of_ten(1e-5) == "1e-5" and power_of_ten(0) == "0" and power_of_ten(-100) == "-1e2"
    assert "$" not in power_of_ten(0.03)


"""Detectors of the events of a run: the two wrinkling onsets and the breakdown.

All detectors look at one relaxed configuration at a time and are tested on
constructed configurations where the answer is known (tests/test_events.py).

* **First-generation onset** (section "Second Generation Wrinkling"): "the
  sudden appearance of a pronounced spectral peak".  Fires at the first state
  whose dominant shape mode (n >= 2) of the outer chain has an amplitude above
  ``threshold`` (a length, by default ``onset_fraction * a3``).  Below the
  onset the relaxed circular state has shape modes at the round-off or
  residual-force level, orders of magnitude below.
* **Second-generation onset**: "a second generation of longer-wavelength
  wrinkles suddenly appears".  The first generation's *band* is fixed at its
  onset: the modes around the peak whose amplitude is at least
  ``band_floor`` of the peak's (:func:`band_edges`); a finite-rate onset
  grows a whole band of unstable modes, and its peak may hop or drift inside
  it afterwards (n 95 -> 71 between two looks): that is still the first
  generation.  Fires at the first state whose largest peak at
  ``n2 <= (1 - mode_gap) n_lo`` (``n_lo`` the band's lowest mode) has an
  amplitude above the largest at ``n >= n_lo``, i.e. a new, longer wave has
  overtaken the first generation.
* **The paper's reading** (``events.detector = "prominence"``): the onsets
  are "easily identified by the sudden appearance of pronounced peaks in the
  Fourier power spectrum", whatever their absolute size (the inset scales the
  first generation's peak by 10^7).  A first generation fires when the
  dominant shape mode's power stands ``prominence`` times above the median
  power of the shape modes (:func:`prominence_of`) *and* has risen suddenly:
  by at least ``rise_factor`` in each of the last ``rise_reports`` intervals
  of ``rise_interval`` strain (:func:`rose_suddenly`), looked at once per
  interval (at the steps that are multiples of it, as the paper looked at its
  reports: a rule tried at every step would find, among the many phases, a
  chance run of rises of a fluctuating residue), and from ``prominence_from``
  strain on: paper_cg's relaxation of the initial noise sweeps a growing,
  prominent peak down through the spectrum in the first 0.005 .. 0.01 of
  strain (N = 600, delta = 1e-4: n = 63 -> 26, power 1e-15 -> 1e-9), which
  every rule on one spectrum's history reads as an onset.  Suddenness is what
  tells a wrinkle from the residue that an incomplete relaxation (paper_cg's
  ftol rule) leaves: that residue can be more prominent than the band
  (10^6 .. 10^8 against 10^5 .. 10^7) and jumps by x10 .. x40 within one
  interval, but falls again in the next, while the band grows in every
  interval (tests/test_prominence_detector.py, and a paper_cg run there).  Four
  intervals, not three: with three, a residue's chance run of rises fired in
  2 of 3 paper_cg runs at delta = 1e-5 (N = 200, J = 0.005 at s = 0.062, n = 2;
  J = 0.02 at 0.087, n = 74, long before the band at 0.144); with four, none
  did, and the bands still fire before the collapse (J = 0.005: 0.072, n = 56;
  J = 0.02: 0.144, n = 40).  The second
  generation is likewise a prominent, suddenly risen peak at
  ``n <= (1 - mode_gap) n_lo`` that dominates the whole spectrum.  The
  default stays ``"amplitude"``: it needs no history, reads every protocol's
  relaxed states the same way, and every result of the project so far used it.
* **For every event** the record holds the outer chain's spectrum one step
  before and at the event (``spectrum_before``, ``spectrum_after``: power per
  mode n = 0 .. N/2, so that the inset can be drawn from any run), the ratio
  of their dominant shape peaks' powers (``power_ratio``, after over before:
  for a second generation the inset's 10^7), the peak's prominence and the
  detector that fired.
* **Breakdown**: "the inner chain passes through the outer chain".  Fires when
  an inner-chain segment intersects an outer-chain segment, or when either
  chain no longer winds once around its centre (:func:`turning_number`
  other than +-1: a collapse can coil both rings several times with no
  crossing in a short window, a state that is no ring any more).  If the
  first generation has not fired by then, it is recorded at the same state.
* **The first generation is a band**, not one mode: besides its peak mode
  (``mode``, the argmax) and its edges, the record holds the band's
  power-weighted centroid ``band_centroid`` and its width ``band_width``, the
  power-weighted standard deviation of n over the band
  (:func:`mdwrinkle.detect.spectra.band_moments`): a band with two near-equal
  peaks (n = 75 and 83) has an argmax that jumps between them from one setting
  to the next, and a centroid that does not.
* **Every event's look resolution.**  A rule fires at the first look at which it
  holds, so the event lies in the strain bracket ``(s_before, s]`` from the
  rule's previous look to this one: ``look_bracket = [s_before, s]`` and
  ``look_resolution = (s - s_before) / 2``, half the strain between looks
  (printed as ``s ± look_resolution``; the event's ``strain`` stays the look
  at which it fired, the bracket's upper end).  The amplitude rule and the
  breakdown look at every step (``delta``); the prominence rule once per
  ``rise_interval`` (:func:`look_steps`).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from mdwrinkle.model.geometry import split_chains
from mdwrinkle.detect.intact import IntactCertificate, intact_margins, separated
from mdwrinkle.detect import long_wave
from mdwrinkle.detect.spectra import (FIRST_SHAPE_MODE, ChainSpectrum, Peak, band_moments, defect_measure,
                               dominant_mode, mode_amplitudes)


@dataclass(frozen=True)
class OnsetCriteria:
    """Thresholds of the onset detectors (see module docstring and ``[events]``).

    ``interval_steps`` is ``events.rise_interval`` in run steps (at least one).
    """

    threshold: float
    mode_gap: float = 0.2
    band_floor: float = 0.1
    detector: str = "amplitude"
    prominence: float = 1e3
    rise_factor: float = 3.0
    rise_reports: int = 4
    interval_steps: int = 100
    start_strain: float = 0.01

    @classmethod
    def of(cls, system) -> "OnsetCriteria":
        """The criteria of a :class:`~mdwrinkle.config.schema.SystemParameters`."""
        e = system.events
        return cls(threshold=e.onset_fraction * system.model.a3, mode_gap=e.mode_gap,
                   band_floor=e.band_floor, detector=e.detector, prominence=e.prominence,
                   rise_factor=e.rise_factor, rise_reports=e.rise_reports,
                   interval_steps=max(1, int(round(e.rise_interval / system.protocol.delta))),
                   start_strain=e.prominence_from)


def first_generation(peak: Peak, criteria: OnsetCriteria) -> bool:
    """Whether the dominant peak is a pronounced wrinkle (amplitude rule of the first generation)."""
    return peak.amplitude > criteria.threshold


def prominence_of(power: np.ndarray, mode: int) -> float:
    """Power of ``mode`` over the median power of the shape modes ``n >= 2``."""
    median = float(np.median(power[FIRST_SHAPE_MODE:]))
    return float(power[mode]) / median if median > 0 else float("inf")


def rose_suddenly(series: np.ndarray, factor: float) -> bool:
    """Whether a mode's powers at successive intervals (oldest first) grew by at least
    ``factor`` in every interval."""
    series = np.asarray(series, dtype=float)
    return len(series) >= 2 and bool(np.all(series[1:] >= factor * series[:-1]))


def _power(spectrum: ChainSpectrum | np.ndarray) -> np.ndarray:
    """The power spectrum of a :class:`~mdwrinkle.detect.spectra.ChainSpectrum`, or the array given."""
    return spectrum.power if isinstance(spectrum, ChainSpectrum) else spectrum


class SpectrumHistory:
    """The outer chain's power spectra a detector looks back at: the last step's (an
    event's ``spectrum_before``) and those at the last steps that are multiples of
    ``every`` (the suddenness rule's samples).  Each is held as the step's
    :class:`~mdwrinkle.detect.spectra.ChainSpectrum` (or a power array), so that a
    spectrum nobody reads is never transformed."""

    def __init__(self, every: int, samples: int):
        self.every = max(1, int(every))
        self.last: tuple[int, ChainSpectrum | np.ndarray] | None = None
        self.samples: deque[tuple[int, ChainSpectrum | np.ndarray]] = deque(maxlen=max(1, samples))

    def push(self, step: int, spectrum: ChainSpectrum | np.ndarray) -> None:
        self.last = (int(step), spectrum)
        if step % self.every == 0:
            self.samples.append((int(step), spectrum))

    def before(self, step: int) -> tuple[int, np.ndarray] | None:
        """``(step, power)`` of the latest state before ``step``."""
        if self.last is None or self.last[0] >= step:
            return None
        return self.last[0], _power(self.last[1])

    def series(self, step: int, power: np.ndarray, mode: int, intervals: int):
        """``mode``'s power at ``step - intervals * every, ..., step - every`` and now; None
        unless ``step`` is a multiple of ``every`` and all those steps are held."""
        if step % self.every:
            return None
        held = dict(self.samples)
        past = [held.get(step - j * self.every) for j in range(intervals, 0, -1)]
        if any(p is None for p in past):
            return None
        return np.array([_power(p)[mode] for p in past] + [power[mode]])

    def arrays(self) -> dict[str, np.ndarray]:
        entries = list(self.samples) + ([self.last] if self.last is not None else [])
        steps = np.array([step for step, _ in entries], dtype=int)
        powers = (np.array([_power(spectrum) for _, spectrum in entries]) if entries
                  else np.zeros((0, 0)))
        return {"history_steps": steps, "history_power": powers}

    def restore(self, arrays: dict[str, np.ndarray]) -> None:
        self.samples.clear()
        self.last = None
        for step, power in zip(arrays.get("history_steps", ()), arrays.get("history_power", ())):
            if self.last is None or int(step) != self.last[0]:
                self.push(int(step), np.array(power))


def sudden_peak(history: SpectrumHistory, step: int, strain: float, power: np.ndarray, mode: int,
                criteria: OnsetCriteria) -> bool:
    """The prominence rule: from ``criteria.start_strain`` on, ``mode`` stands
    ``criteria.prominence`` above the median shape mode and rose by ``rise_factor`` in
    each of the last ``rise_reports`` intervals."""
    if strain < criteria.start_strain or prominence_of(power, mode) <= criteria.prominence:
        return False
    series = history.series(step, power, mode, criteria.rise_reports)
    return series is not None and rose_suddenly(series, criteria.rise_factor)


def band_edges(power: np.ndarray, n_particles: int, peak_mode: int, floor: float) -> tuple[int, int]:
    """``(n_lo, n_hi)``: the contiguous modes around ``peak_mode`` whose amplitude is at
    least ``floor`` times the peak's (the first generation's band)."""
    amplitudes = mode_amplitudes(power, n_particles)
    level = floor * amplitudes[peak_mode]
    lo = hi = peak_mode
    while lo - 1 >= FIRST_SHAPE_MODE and amplitudes[lo - 1] >= level:
        lo -= 1
    while hi + 1 < len(amplitudes) and amplitudes[hi + 1] >= level:
        hi += 1
    return lo, hi


def second_generation(outer: np.ndarray | ChainSpectrum, band_lowest_mode: int,
                      criteria: OnsetCriteria, sudden=None) -> Peak | None:
    """The longer-wavelength peak that has overtaken the first generation, if any.

    ``outer`` is the outer chain ``(N, 2)``, or its :class:`~mdwrinkle.detect.spectra.ChainSpectrum`.

    ``band_lowest_mode`` is ``n_lo`` of the first generation's band
    (:func:`band_edges`; for a single-mode first generation, its mode).  The
    peak must lie at ``n <= (1 - mode_gap) n_lo`` and exceed every mode at
    ``n >= n_lo``; and, by the amplitude rule, exceed the onset threshold, or
    by the prominence rule satisfy ``sudden(power, mode)`` (:func:`sudden_peak`).
    """
    longest_allowed = int(np.floor((1.0 - criteria.mode_gap) * band_lowest_mode))
    if longest_allowed < FIRST_SHAPE_MODE:
        return None
    spectrum = outer if isinstance(outer, ChainSpectrum) else ChainSpectrum(outer)
    long_peak, power = spectrum.peak(max_mode=longest_allowed), spectrum.power
    band_amplitude = float(np.max(mode_amplitudes(power, spectrum.n_particles)[band_lowest_mode:]))
    if long_peak.amplitude <= band_amplitude:
        return None
    if criteria.detector == "prominence":
        return long_peak if sudden(power, long_peak.mode) else None
    return long_peak if long_peak.amplitude > criteria.threshold else None


def _segments_cross(p, p2, q, q2) -> np.ndarray:
    """Proper intersection of segments p-p2 and q-q2 (arrays of shape (..., 2), broadcast)."""

    def orient(a, b, c):
        return np.sign((b[..., 0] - a[..., 0]) * (c[..., 1] - a[..., 1])
                       - (b[..., 1] - a[..., 1]) * (c[..., 0] - a[..., 0]))

    return (orient(p, p2, q) * orient(p, p2, q2) < 0) & (orient(q, q2, p) * orient(q, q2, p2) < 0)


def _next(points: np.ndarray) -> np.ndarray:
    """Each point's successor along the closed chains (axis -2), as ``np.roll(points, -1, -2)``
    does, by slicing (a fifth of its cost: this runs after every step)."""
    return np.concatenate((points[..., 1:, :], points[..., :1, :]), axis=-2)


def _squared_norms(vectors: np.ndarray) -> np.ndarray:
    return vectors[..., 0] * vectors[..., 0] + vectors[..., 1] * vectors[..., 1]


def _separated_by_a_circle(outer: np.ndarray, inner: np.ndarray) -> bool:
    """A sufficient condition for no crossing, O(N) and cheap: a circle about the
    outer centroid separates the chains (:func:`mdwrinkle.detect.intact.separated`)."""
    centre = outer.sum(axis=0) / len(outer)
    return separated(_squared_norms(outer - centre).min(),
                     0.25 * _squared_norms(_next(outer) - outer).max(),
                     _squared_norms(inner - centre).max())


def chains_cross(positions: np.ndarray, window: int | None = None) -> bool:
    """Whether any inner-chain segment crosses an outer-chain segment.

    Parameters
    ----------
    positions : (2N, 2) array
    window : int, optional
        Only segments whose indices differ by at most ``window`` are compared
        (O(N window) work).  ``None`` compares all pairs at once (O(N^2) numbers,
        about a millisecond at N = 200): a collapsed ring can meet itself across,
        far from the rungs (``events.crossing_window = 0``, the default).
    """
    outer, inner = split_chains(positions)
    if _separated_by_a_circle(outer, inner):
        return False
    n = len(outer)
    p, p2 = inner, _next(inner)
    if window is None or 2 * window + 1 >= n:
        # every pair: two segments that cross have midpoints at most the sum of their
        # half-lengths apart ((N, N) arrays), and only those pairs are tested exactly
        q, q2 = outer, _next(outer)
        mid_p, mid_q = 0.5 * (p + p2), 0.5 * (q + q2)
        reach = np.sqrt(_squared_norms(p2 - p))[:, None] + np.sqrt(_squared_norms(q2 - q))[None]
        apart = mid_p[:, None] - mid_q[None]
        i, j = np.nonzero(_squared_norms(apart) <= 0.25 * reach * reach)
        return bool(_segments_cross(p[i], p2[i], q[j], q2[j]).any())
    for k in range(-window, window + 1):
        q = np.roll(outer, -k, axis=0)
        if _segments_cross(p, p2, q, np.roll(q, -1, axis=0)).any():
            return True
    return False


def turning_numbers(chains: np.ndarray) -> np.ndarray:
    """How many times each closed chain's tangent turns around (+1 for a simple
    counter-clockwise ring): the sum of the turning angles between its bonds over 2 pi.

    Parameters
    ----------
    chains : (..., M, 2) array
        One chain, or several of the same length stacked (e.g. ``positions.reshape(2, N, 2)``).

    Returns
    -------
    int array of shape ``chains.shape[:-2]``
    """
    bonds = _next(chains) - chains
    following = _next(bonds)
    cross = bonds[..., 0] * following[..., 1] - bonds[..., 1] * following[..., 0]
    dot = bonds[..., 0] * following[..., 0] + bonds[..., 1] * following[..., 1]
    return np.rint(np.arctan2(cross, dot).sum(axis=-1) / (2.0 * np.pi)).astype(int)


def turning_number(chain: np.ndarray) -> int:
    """:func:`turning_numbers` of one ``(M, 2)`` chain."""
    return int(turning_numbers(chain))


def broken(positions: np.ndarray, window: int | None = None) -> str | None:
    """Why the rings are broken down, or None: ``"crossing"`` (:func:`chains_cross`)
    or ``"winding"`` (a chain's :func:`turning_number` is not +-1)."""
    if intact_margins(positions) is not None:  # a cheap proof of the answer None
        return None
    if chains_cross(positions, window=window):
        return "crossing"
    if np.any(np.abs(turning_numbers(positions.reshape(2, -1, 2))) != 1):
        return "winding"
    return None


#: Event names, in the order they can happen.
EVENTS = ("first_generation", "second_generation", "breakdown")

#: The events with a wrinkle pattern, read by the onset rules (the other: the breakdown).
PATTERN_EVENTS = ("first_generation", "second_generation")


def look_steps(name: str, criteria: OnsetCriteria) -> int:
    """Run steps between two looks of the rule of event ``name``: the prominence rule of
    the pattern events looks once per ``criteria.interval_steps``, every other rule
    (the amplitude rule, the breakdown) at every step."""
    return criteria.interval_steps if (name in PATTERN_EVENTS
                                       and criteria.detector == "prominence") else 1


def look_bracket(step: int, every: int, delta: float) -> tuple[float, float]:
    """``(s_before, s)``: the strains of the look before ``step`` (the last multiple of
    ``every`` below it; the start, 0, for the first) and of ``step`` itself, at
    ``delta`` of strain per step."""
    before = ((int(step) - 1) // every) * every if step > 0 else 0
    return max(before, 0) * delta, int(step) * delta


class EventDetector:
    """The event policy of a run: which event fires when, and what is recorded.

    Call :meth:`detect` with each new state; it returns the names of the
    events that fired (several can fire in one step: a coarse step or a
    subcritical onset may go from the circle straight to crossed chains).
    A second generation is not looked for in a state whose chains cross:
    that is no wrinkle pattern.  :attr:`events` holds each event's record,
    :attr:`positions` each event's state; :meth:`state`/:meth:`restore` carry
    them through a checkpoint.

    Parameters
    ----------
    system : SystemParameters
    """

    def __init__(self, system):
        self.criteria = c = OnsetCriteria.of(system)
        self.crossing_window = system.events.crossing_window
        self.delta = system.protocol.delta
        self.events: dict[str, dict] = {}
        self.positions: dict[str, np.ndarray] = {}
        self.band_edge: int | None = None
        self.history = SpectrumHistory(c.interval_steps, c.rise_reports)
        self._now: tuple[int, ChainSpectrum] | None = None  # (step, outer spectrum) of detect's state
        self.intact = IntactCertificate()  # proves most states unbroken at a fifth of the cost

    def _spectra_around(self, step: int, positions: np.ndarray) -> dict:
        """The record's spectra one step before and at ``step``, and their peaks' power ratio."""
        if self._now is not None and self._now[0] == step:
            after = _power(self._now[1])
        else:  # a state that detect() did not see (a failed step, a placed start)
            after = dominant_mode(split_chains(positions)[0])[1]
        n_after = FIRST_SHAPE_MODE + int(np.argmax(after[FIRST_SHAPE_MODE:]))
        extra = {"detector": self.criteria.detector, "spectrum_after": after.tolist(),
                 "prominence": prominence_of(after, n_after)}
        earlier = self.history.before(step)
        if earlier is not None:
            before_step, before = earlier
            n_before = FIRST_SHAPE_MODE + int(np.argmax(before[FIRST_SHAPE_MODE:]))
            extra.update(spectrum_before=before.tolist(), spectrum_before_step=before_step,
                         peak_mode_before=n_before, peak_mode_after=n_after,
                         power_ratio=float(after[n_after] / before[n_before])
                         if before[n_before] > 0 else float("inf"))
        return extra

    def record(self, name: str, positions: np.ndarray, strain: float, step: int, a2: float,
               peak: Peak | None = None, **extra) -> dict:
        """Record event ``name`` at this state (its mode, amplitude, wavelength, defect if a peak)."""
        before = min(look_bracket(step, look_steps(name, self.criteria), self.delta)[0],
                     float(strain))  # a placed state's strain may lie off the grid
        record = {"strain": float(strain), "step": int(step), "a2": float(a2),
                  "look_bracket": [before, float(strain)],
                  "look_resolution": 0.5 * (float(strain) - before),
                  **self._spectra_around(step, positions)}
        if peak is not None:
            record.update(mode=int(peak.mode), amplitude=peak.amplitude, wavelength=peak.wavelength,
                          defect=defect_measure(split_chains(positions)[0]))
        record.update(extra)
        self.events[name] = record
        self.positions[name] = np.array(positions, copy=True)
        return record

    def detect(self, positions: np.ndarray, strain: float, step: int, a2: float,
               outer_spectrum: ChainSpectrum | None = None) -> list[str]:
        """Look for events in a new state; returns the names of those that fired.

        ``outer_spectrum`` is the outer chain's :class:`~mdwrinkle.detect.spectra.ChainSpectrum`
        of ``positions`` where the caller already has it (the run's
        :class:`~mdwrinkle.detect.spectra.StateSpectra`, shared with its reporters).
        """
        events, fired, c = self.events, [], self.criteria
        outer = split_chains(positions)[0]
        spectrum = ChainSpectrum(outer) if outer_spectrum is None else outer_spectrum
        self._now = (int(step), spectrum)

        def sudden(power_of: np.ndarray, mode: int) -> bool:
            return sudden_peak(self.history, step, strain, power_of, mode, c)

        why = (None if "breakdown" in events or self.intact.holds(positions)
               else broken(positions, window=self.crossing_window or None))
        crossed = why is not None
        if "first_generation" not in events:
            if c.detector == "prominence":
                onset = sudden(spectrum.power, spectrum.dominant.mode)
            else:  # no transform while no mode can be above the threshold
                onset = (spectrum.amplitude_bound > c.threshold
                         and first_generation(spectrum.dominant, c))
            if onset or crossed:
                peak, power = spectrum.dominant, spectrum.power
                lo, hi = band_edges(power, len(outer), peak.mode, self.criteria.band_floor)
                band = band_moments(power, lo, hi)
                self.record("first_generation", positions, strain, step, a2, peak,
                            band_lowest_mode=lo, band_highest_mode=hi,
                            band_centroid=band.centroid, band_width=band.width,
                            **({"at_breakdown": True} if crossed else {}))
                self.band_edge = lo
                fired.append("first_generation")
        elif "second_generation" not in events and not crossed and "breakdown" not in events:
            peak = second_generation(spectrum, self.band_edge, c, sudden)
            if peak is not None:
                first = events["first_generation"]
                self.record("second_generation", positions, strain, step, a2, peak,
                            first_generation_life=float(strain) - first["strain"],
                            **long_wave.describe(outer))  # extended, or a localized fold
                fired.append("second_generation")
        if crossed:
            self.record("breakdown", positions, strain, step, a2, kind=why)
            if "first_generation" in events:
                events["breakdown"]["after_first_generation"] = (
                    float(strain) - events["first_generation"]["strain"])
            fired.append("breakdown")
        self.history.push(step, spectrum)
        return fired

    def state(self) -> tuple[dict, dict[str, np.ndarray]]:
        """``(meta, arrays)``: JSON-able records, the events' positions, the spectra history."""
        return ({"events": self.events, "band_edge": self.band_edge},
                {**{f"event_{k}": v for k, v in self.positions.items()},
                 **{f"detector_{k}": v for k, v in self.history.arrays().items()}})

    def restore(self, meta: dict, arrays: dict[str, np.ndarray]) -> None:
        self.events = meta["events"]
        self.band_edge = meta["band_edge"]
        self.positions = {name: np.array(arrays[f"event_{name}"]) for name in self.events}
        self.history.restore({k[len("detector_"):]: v for k, v in arrays.items()
                              if k.startswith("detector_")})

"""The linear-growth picture of a finite-rate shrink, shared by the finite-rate figure scripts.

``analysis.fig5_rate`` (onsets against J at several rates) and
``analysis.wavelength_rate`` (the first generation's mode against the rate) place
their points and read them with it: the dispersion ``lambda_n(s)`` of the
circular state (Eq. sim; :func:`mdwrinkle.theory.stability.dispersion`), the
breathing lag of the mean compression behind ``a2(t)``, the growth each mode
accumulates at a rate, the onset it predicts, and from it the ``max_strain`` of a
point; the readings of the model and their J values and rates by mode.
"""

from __future__ import annotations

import math

import numpy as np

from analysis.lib import paths
from mdwrinkle.config.schema import ModelParameters, SystemParameters, load_system
from mdwrinkle.detect.events import OnsetCriteria
from mdwrinkle.detect.spectra import FIRST_SHAPE_MODE
from mdwrinkle.theory.stability import dispersion, mode_eigenvalues

#: The system every reading starts from: the packaged default.
SYSTEM = paths.ROOT / "mdwrinkle" / "systems" / "default.toml"

#: Amplitude each mode starts from in the linear-growth prediction (initial
#: noise RMS 1e-6 per coordinate spread over ~N/2 modes); used only to place
#: ``protocol.max_strain`` of each point, never as a result.
A0 = 1e-7
#: Strain past the predicted onset at which a point stops if it never breaks down.
MARGIN = 0.12
#: The same for the fold family, whose second event comes 0.03-0.1 after the first.
FOLD_MARGIN = 0.16
#: Largest max_strain of any point.
MAX_STRAIN_CAP = 0.9
#: A first-generation mode at or above this fraction of N is at the lattice limit (N/2).
LATTICE_FRACTION = 0.45

TINY_MODEL = {"N": 24, "R0": 1.8}  # the default's lattice spacing, 24 particles


def base_system(model: dict | None = None, protocol: dict | None = None) -> SystemParameters:
    """mdwrinkle/systems/default.toml with some [model] and [protocol] keys changed."""
    return load_system(SYSTEM).replace(model=model or {}, protocol=protocol or {})


#: The second reading: the few-wavelength family of analysis/finite_rate_exploration.md
#: (V1 = V2 = 10, V3 = 0.1, a3 = 2), the only one there with detected second
#: generations (trains of folds, not an extended wrinkle; see that file).
FOLD_FAMILY = {"V1": 10.0, "V2": 10.0, "V3": 0.1, "a3": 2.0}

#: Figure titles of the readings.
READING_TITLES = {"default": "default system (bond normals)",
                  "fold_family": "thick bilayer (bond normals)"}


def setups(args) -> list[dict]:
    """The readings of a mode (tiny / quick / full): name, model changes, J values,
    rates, protocol changes and MARGIN of each."""
    if args.tiny:
        return [{"name": "default", "model": TINY_MODEL, "J": [0.005, 0.01, 0.03],
                 "rates": [3e-4, 1e-3], "margin": MARGIN,
                 "protocol": {"delta": 1e-3, "report_every": 1, "trajectory_every": 10,
                              "checkpoint_every": 100}}]
    if args.quick:
        J_default, J_fold = [0.003, 0.005, 0.01, 0.02, 0.03, 0.05, 0.1], [0.1, 0.2, 0.3, 0.5, 1, 2, 3]
        rates_default, rates_fold = [1e-4, 3e-4, 1e-3], [5e-5, 1.5e-4, 5e-4]
    else:
        J_default = [float(j) for j in np.geomspace(0.003, 0.1, 11)]
        J_fold = [float(j) for j in np.geomspace(0.1, 3.0, 11)]
        rates_default, rates_fold = [5e-5, 1e-4, 2e-4, 5e-4, 1e-3], [2e-5, 5e-5, 1.5e-4, 5e-4]
    return [{"name": "default", "model": {}, "J": J_default, "rates": rates_default,
             "margin": MARGIN, "protocol": {}},
            {"name": "fold_family", "model": FOLD_FAMILY, "J": J_fold, "rates": rates_fold,
             "margin": FOLD_MARGIN, "protocol": {}}]


def dispersion_table(model: ModelParameters, max_strain: float, ds: float = 1e-3):
    """``(strains, eigenvalues)``: ``lambda_n(s)`` of the circular state on ``0, ds, .. >= max_strain``.

    ``lambda_n`` is the lowest Hessian eigenvalue of mode ``n``
    (:func:`mdwrinkle.theory.stability.dispersion`, Eq. sim); zero modes give +inf.
    """
    strains = np.arange(0.0, max_strain + ds * 1.5, ds)
    return strains, np.array([np.nan_to_num(dispersion(model, s), nan=np.inf) for s in strains])


def breathing_time(model: ModelParameters) -> float:
    """Relaxation time ``1 / lambda`` of the uniform (n = 0) breathing of the stress-free rings.

    ``lambda`` is the smallest n = 0 eigenvalue at s = 0 that is not a zero
    mode (:func:`mdwrinkle.theory.stability.mode_eigenvalues`; the relative rotation
    of the two chains is free at s = 0).  It scales as ``1/R^2``: 0.0508 at
    N = 200, R0 = 15, 0.0057 at N = 600, R0 = 45 (default springs).
    """
    values = np.sort(mode_eigenvalues(model, 0.0)[0])
    values = values[np.isfinite(values)]
    return float(1.0 / values[values > 1e-9 * values.max()][0])


def lagged_strain(strain, rate: float, tau: float):
    """The strain the circular state has reached when the inner ring has been shrunk to ``strain``.

    The mean compression relaxes at ``1/tau`` (:func:`breathing_time`) behind
    ``a2(t)``: ``d s_eff/dt = (s - s_eff)/tau`` with ``s = rate t``, so
    ``s_eff = s - rate tau (1 - exp(-s / (rate tau)))``: a lag ``rate tau``
    once ``s >> rate tau`` (measured, J = 0.1: 0.02 at N = 200, rate 1e-3;
    0.018 at N = 600, rate 1e-4).
    """
    strain = np.asarray(strain, float)
    lag = rate * tau
    return strain - lag * (1.0 - np.exp(-strain / lag))


def growth_table(table, rate: float, tau: float = 0.0):
    """Accumulated linear growth of every mode of the circular state at a rate.

    In the overdamped flow (mobility 1) a small mode ``n`` of the circle grows
    as ``exp(sigma_n t)``, ``sigma_n = -lambda_n``, evaluated at the lagged
    strain (:func:`lagged_strain`; ``tau = 0``: no lag).  With ``s = rate t``
    the log-amplitude gained up to ``s`` is ``G_n(s) / rate``,
    ``G_n(s) = int_0^s max(sigma_n, 0) ds'`` (rectangle rule; decay is
    neglected: the noise keeps every mode at its floor).

    Parameters
    ----------
    table : (strains, eigenvalues) of :func:`dispersion_table`

    Returns
    -------
    strains : (K,) array
    growth : (K, N//2 + 1) array
        ``G_n(s)``, zero for ``n < 2`` (shift and drift).
    """
    strains, eig = table
    ds = strains[1] - strains[0]
    effective = lagged_strain(strains, rate, tau) if tau > 0 else strains
    lam = np.array([np.interp(effective, strains, np.clip(eig[:, n], -1e300, 1e300))
                    for n in range(eig.shape[1])]).T
    sigma = np.clip(-lam, 0.0, None)
    sigma[:, :FIRST_SHAPE_MODE] = 0.0
    return strains, np.cumsum(sigma, axis=0) * ds


def predicted_onset(strains, growth, rate: float, gain: float):
    """``(strain, mode)`` where the largest ``G_n / rate`` first reaches ``gain``, or None."""
    best = growth.max(axis=1) / rate
    hit = np.flatnonzero(best >= gain)
    if hit.size == 0:
        return None
    i = int(hit[0])
    return float(strains[i]), int(np.argmax(growth[i]))


def point_max_strain(system: SystemParameters, table, margin: float = MARGIN) -> float:
    """``protocol.max_strain`` of a point: predicted onset (with the breathing lag) + ``margin``
    (rounded up, 2 decimals); ``table`` is the :func:`dispersion_table` of its model."""
    gain = math.log(OnsetCriteria.of(system).threshold / A0)
    rate = system.protocol.rate
    strains, growth = growth_table(table, rate, breathing_time(system.model))
    found = predicted_onset(strains, growth, rate, gain)
    s = MAX_STRAIN_CAP if found is None else min(MAX_STRAIN_CAP, found[0] + margin)
    return round(math.ceil(s * 100) / 100, 2)

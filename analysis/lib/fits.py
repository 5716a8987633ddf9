"""Power-law fits of the analysis scripts, with an uncertainty: ``y = A x^beta`` by least squares in
log-log (the paper's laws, e.g. ``lambda ~ J^(1/2)``, are power laws)."""

from __future__ import annotations

import math

import numpy as np


def fit_power(x, y) -> tuple[float, float, float]:
    """Least squares ``log y = log A + beta log x``: (beta, stderr of beta, A).

    stderr is nan for two points (no residual left).
    """
    x, y = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    if len(x) < 2:
        return math.nan, math.nan, math.nan
    if len(x) == 2:
        beta = (y[1] - y[0]) / (x[1] - x[0])
        return float(beta), math.nan, float(math.exp(y[0] - beta * x[0]))
    coeffs, cov = np.polyfit(x, y, 1, cov=True)
    return float(coeffs[0]), float(math.sqrt(cov[0, 0])), float(math.exp(coeffs[1]))

"""The table of a sweep as a figure: the onsets against the swept key (``OUT/sweep.png``).

For each point of ``sweep.csv`` (:func:`mdwrinkle.sweep.read_table`): the
linear-stability onset ``s_c`` of the circular state (Eq. sim), the strains
of the first and second generation and of the breakdown, the first
generation's mode written beside its marker.  Where the swept key and every
strain drawn are positive, on log-log axes, each quantity of two or more
points with its power law ``s = A key^beta`` fitted (least squares on the
logarithms) as a thin line, its exponent in the legend (:func:`power_law`);
otherwise a numeric key spanning more than a decade on a log axis; a text key
(``model.bending``) as categories.  With several swept keys, the points are
grouped by the values of the others, one colour per group.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Mapping, Sequence

from mdwrinkle.plots.figure import axes_or_new, plain_log_axis, save

__all__ = ["log_log", "plot_sweep", "power_law"]

#: The quantities drawn: column of sweep.csv, label, marker, line style.
QUANTITIES = (
    ("linear_onset_strain", "linear onset s_c", "_", "--"),
    ("first_strain", "first generation", "o", "-"),
    ("second_strain", "second generation", "s", "-"),
    ("breakdown_strain", "breakdown", "x", ":"),
)


def _number(value: Any) -> float | None:
    if value is None or isinstance(value, bool):
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _groups(rows: Sequence[Mapping[str, Any]], key: str, others: Sequence[str]):
    groups: dict[tuple, list] = {}
    for row in rows:
        groups.setdefault(tuple(row.get(k) for k in others), []).append(row)
    return groups


def power_law(xs: Sequence[float], ys: Sequence[float]) -> tuple[float, float] | None:
    """``(beta, A)`` of ``y = A x^beta`` fitted by least squares to ``log y`` against
    ``log x``; None with fewer than two distinct positive x (or any value <= 0)."""
    import numpy as np

    if len(set(xs)) < 2 or min(xs) <= 0 or min(ys) <= 0:
        return None
    beta, log_a = np.polyfit(np.log(np.asarray(xs, float)), np.log(np.asarray(ys, float)), 1)
    return float(beta), float(np.exp(log_a))


def log_log(rows: Sequence[Mapping[str, Any]], key: str) -> bool:
    """Whether the sweep is drawn on log-log axes: every value of ``key`` is a positive
    number and so is every strain drawn (:data:`QUANTITIES`), at least one."""
    xs = [_number(row.get(key)) for row in rows]
    ys = [_number(row.get(column)) for row in rows for column, *_ in QUANTITIES]
    ys = [y for y in ys if y is not None]
    return bool(xs) and all(x is not None and x > 0 for x in xs) and bool(ys) and min(ys) > 0


def plot_sweep(rows: Sequence[Mapping[str, Any]], key: str, path: str | Path | None = None, *,
               keys: Sequence[str] | None = None, ax=None):
    """Draw the onsets of a sweep against ``key``.

    Parameters
    ----------
    rows : sequence of mappings
        The rows of ``sweep.csv`` (:func:`mdwrinkle.sweep.read_table`): the
        swept keys and :data:`mdwrinkle.sweep.COLUMNS`.
    key : str
        The swept key on the x axis (e.g. ``"model.J"``).
    path : path, optional
        Image file to write (its folder is created).
    keys : sequence of str, optional
        All swept keys; the points are grouped by the others' values.
    ax : matplotlib Axes, optional
        Draw on this axes (default: a new figure).

    Returns
    -------
    matplotlib.figure.Figure
        The figure drawn on.
    """
    ax = axes_or_new(ax, 6.0, 4.0)
    others = [k for k in (keys or ()) if k != key]
    values = [row.get(key) for row in rows]
    numeric = all(_number(v) is not None for v in values) and bool(values)
    categories = list(dict.fromkeys(str(v) for v in values))

    def x_of(row):
        return _number(row.get(key)) if numeric else categories.index(str(row.get(key)))

    colours = [f"C{i}" for i in range(10)]
    logarithmic = numeric and log_log(rows, key)
    drawn_any, drawn_x, drawn_y = False, [], []
    for index, (group, members) in enumerate(_groups(rows, key, others).items()):
        members = sorted(members, key=x_of)
        colour = colours[index % len(colours)]
        suffix = ", ".join(f"{k} = {v}" for k, v in zip(others, group))
        for column, label, marker, style in QUANTITIES:
            points = [(x_of(r), _number(r.get(column))) for r in members]
            points = [(x, y) for x, y in points if y is not None]
            if not points:
                continue
            drawn_any = True
            xs, ys = zip(*points)
            drawn_x += xs
            drawn_y += ys
            ax.plot(xs, ys, marker=marker, ls=style if not logarithmic else "none", color=colour,
                    lw=0.9, ms=6, label=label + (f" ({suffix})" if suffix else ""))
            fit = power_law(xs, ys) if logarithmic else None
            if fit is not None:
                beta, prefactor = fit
                import numpy as np

                line = np.geomspace(min(xs), max(xs), 50)
                ax.plot(line, prefactor * line ** beta, ls=style, color=colour, lw=0.8, alpha=0.8,
                        label=f"fit: {prefactor:.3g} x {key}^{beta:.3f}")
            if column == "first_strain":
                for row in members:
                    y, mode = _number(row.get(column)), row.get("first_mode")
                    if y is not None and mode is not None:
                        ax.annotate(f"n = {mode}", (x_of(row), y), textcoords="offset points",
                                    xytext=(4, 4), fontsize=7, color=colour)
    if logarithmic:
        ax.set_xscale("log")
        ax.set_yscale("log")
        plain_log_axis(ax.xaxis, drawn_x)
        plain_log_axis(ax.yaxis, drawn_y)
    elif numeric:
        xs = [_number(v) for v in values]
        if min(xs) > 0 and max(xs) > 10 * min(xs):
            ax.set_xscale("log")
    else:
        ax.set_xticks(range(len(categories)), categories)
    if not drawn_any:
        ax.text(0.5, 0.5, "no onset in any point", ha="center", va="center",
                transform=ax.transAxes)
    ax.margins(x=0.1)  # room for the mode labels beside the outer points
    ax.set_xlabel(key)
    ax.set_ylabel("strain s = 1 - a2/a2_0")
    ax.set_title(f"sweep of {key}: onsets and breakdown ({len(rows)} points"
                 + ("; log-log, power laws fitted)" if logarithmic else ")"), fontsize=10)
    if drawn_any:
        ax.legend(fontsize=7)
    figure = ax.figure
    if path is not None:
        save(figure, path)
    return figure

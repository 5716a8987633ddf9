"""Figures made without pyplot: created here, saved where asked, returned to the caller.

A :class:`matplotlib.figure.Figure` made this way is not registered with
pyplot, so the plot functions neither leak open figures in a long session
nor depend on the backend: a notebook shows the returned figure, a script
saves it again (``fig.savefig``).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Sequence

from matplotlib.figure import Figure

from mdwrinkle.errors import ParameterError

__all__ = ["axes_or_new", "image_path", "log_ticks", "new_figure", "plain_log_axis", "plain_log_labels",
           "power_of_ten", "save"]

#: Most labelled ticks on a logarithmic axis of few points (J, a swept key).
MAX_LOG_TICKS = 6

#: zlib level of the PNG files: 1 writes several times faster than matplotlib's 6, for
#: files about a third larger (line drawings compress well either way).
PNG_COMPRESSION = 1

#: Suffix given to an image path without one (matplotlib's default format).
DEFAULT_SUFFIX = ".png"


def new_figure(width: float, height: float, layout: str | None = "constrained") -> Figure:
    """A ``width`` x ``height`` inch figure (constrained layout keeps titles, labels and
    legends attached to an axes inside it)."""
    return Figure(figsize=(width, height), layout=layout)


def axes_or_new(ax, width: float, height: float):
    """``ax``, or the one axes of a new ``width`` x ``height`` figure if ``ax`` is None
    (for plot functions that take ``ax=``)."""
    return new_figure(width, height).subplots() if ax is None else ax


def image_path(path: str | Path, supported) -> Path:
    """The file matplotlib writes for ``path``: ``.png`` appended if it has no suffix.

    Parameters
    ----------
    path : path
    supported : iterable of str
        Accepted formats without the dot (a canvas's ``get_supported_filetypes()``).

    Raises
    ------
    ParameterError
        If the suffix is not an image format matplotlib writes.
    """
    path = Path(path)
    if not path.suffix:
        return path.with_name(path.name + DEFAULT_SUFFIX)
    formats = sorted(supported)
    if path.suffix[1:].lower() not in formats:
        raise ParameterError(
            f"image {path}: unknown image format {path.suffix!r}; accepted: "
            + ", ".join("." + f for f in formats)
        )
    return path


def power_of_ten(value: float, _position=None) -> str:
    """A tick label in plain text: ``1e-05`` -> ``1e-5``, ``0`` -> ``0``, ``-0.01`` -> ``-1e-2``,
    other values in 2 significant digits (no TeX: matplotlib's mathtext costs a parse per label)."""
    if value == 0:
        return "0"
    exponent = math.log10(abs(value))
    if abs(exponent - round(exponent)) < 1e-9:
        return ("-" if value < 0 else "") + f"1e{int(round(exponent))}"
    return f"{value:.2g}"


def plain_log_labels(axis) -> None:
    """Label a logarithmic (or symmetric-log) ``axis`` (``ax.xaxis``/``ax.yaxis``) with
    :func:`power_of_ten`, without minor ticks (over many decades they are a hundred
    tick objects, most of a figure's drawing time)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter, NullLocator

    axis.set_major_formatter(FuncFormatter(power_of_ten))
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def log_ticks(values: Sequence[float], most: int = MAX_LOG_TICKS) -> list[float]:
    """Ticks of a logarithmic axis through positive ``values``: the values themselves
    if there are at most ``most`` of them, else ``1, 2, 5 x 10^k`` within their range
    (a finer set where that gives fewer than three), thinned to at most ``most`` (so
    that no two labels overlap)."""
    values = sorted({float(v) for v in values if v > 0})
    if not values:
        return []
    if len(values) <= most:
        return values
    low, high = values[0], values[-1]
    decades = range(int(math.floor(math.log10(low))), int(math.ceil(math.log10(high))) + 1)
    for mantissas in ((1, 2, 5), (1, 1.5, 2, 3, 4, 5, 6, 8)):  # the finer set within a decade
        ticks = [m * 10.0 ** k for k in decades for m in mantissas if low <= m * 10.0 ** k <= high]
        if len(ticks) >= 3:
            break
    step = math.ceil(len(ticks) / most) or 1
    return ticks[::step] or [low, high]


def plain_log_axis(axis, values: Sequence[float], most: int = MAX_LOG_TICKS) -> None:
    """Label a logarithmic ``axis`` (an ``ax.xaxis``/``ax.yaxis``) only at :func:`log_ticks`
    of ``values``, in plain numbers (``0.02``, not ``2 x 10^-2``), minor ticks unlabelled."""
    from matplotlib.ticker import FixedLocator, FuncFormatter, NullFormatter, NullLocator

    plain = FuncFormatter(lambda value, _: f"{value:.3g}")
    axis.set_major_locator(FixedLocator(log_ticks(values, most)))
    axis.set_major_formatter(plain)
    axis.set_minor_locator(NullLocator())
    axis.set_minor_formatter(NullFormatter())


def save(fig: Figure, path: str | Path, dpi: int = 110, **savefig_kwargs) -> Path:
    """Write ``fig`` to ``path`` (``.png`` appended if it has no suffix; its folder created;
    PNG at zlib level :data:`PNG_COMPRESSION`).

    Returns
    -------
    Path
        The file written.
    """
    path = image_path(path, fig.canvas.get_supported_filetypes())
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".png":
        savefig_kwargs.setdefault("pil_kwargs", {"compress_level": PNG_COMPRESSION})
    fig.savefig(path, dpi=dpi, **savefig_kwargs)
    return path

"""Figures made without pyplot: created here, saved where asked, returned to the caller.

A :class:`matplotlib.figure.Figure` made this way is not registered with
pyplot, so the plot functions neither leak open figures in a long session
nor depend on the backend: a notebook shows the returned figure, a script
saves it again (``fig.savefig``).
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

from mdwrinkle.errors import ParameterError

__all__ = ["axes_or_new", "image_path", "new_figure", "save"]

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


def save(fig: Figure, path: str | Path, dpi: int = 110, **savefig_kwargs) -> Path:
    """Write ``fig`` to ``path`` (``.png`` appended if it has no suffix; its folder created).

    Returns
    -------
    Path
        The file written.
    """
    path = image_path(path, fig.canvas.get_supported_filetypes())
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, **savefig_kwargs)
    return path

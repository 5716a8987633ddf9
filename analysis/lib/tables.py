"""The one markdown table writer of the analysis scripts, and the number formats of its cells.

Every report of analysis/ (benchmark.md, platforms.md, goals.md, ...) writes its
tables through :func:`markdown_table`, so that they all read alike.
"""

from __future__ import annotations

import math
from typing import Iterable, Sequence


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[object]]) -> list[str]:
    """The lines of a markdown table: ``header``, the rule, one line per row.

    Parameters
    ----------
    header : sequence of str
        The column names.
    rows : iterable of sequences
        The cells of each row, formatted with ``str`` (format numbers before, e.g. with
        :func:`fmt`); a row must have as many cells as ``header``.

    Returns
    -------
    list of str
        ``["| a | b |", "|---|---|", "| 1 | 2 |", ...]``.

    Raises
    ------
    ValueError
        A row whose number of cells is not the header's.
    """
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for row in rows:
        cells = [str(cell) for cell in row]
        if len(cells) != len(header):
            raise ValueError(f"markdown_table: a row has {len(cells)} cells, the header {len(header)}")
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def fmt(value: float | None, digits: int = 3) -> str:
    """``value`` with ``digits`` significant digits, ``n/a`` for None, NaN and infinities."""
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def fmt_spec(value: float | None, spec: str, missing: str = "-") -> str:
    """``format(value, spec)``, or ``missing`` for None and NaN."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return missing
    return format(value, spec)

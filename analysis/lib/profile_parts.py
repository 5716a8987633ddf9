"""Time by part of a program from one cProfile run: each part's own time, less the time of
the other parts inside it.

A *part* is a function (a method of a class, a module's function); its key is
the one :mod:`pstats` uses, ``(file, first line, name)`` of its code.  cProfile
records, for every function, its own time by direct caller; :func:`exclusive_times`
hands each function's own time up the call graph to the innermost part above
it.  A function's own time is split among its callers exactly (cProfile keeps it
by caller); further up, the time a function spent in the functions it called is
split among its own callers in proportion to what each caller's calls spent in
callees (the rule of gprof, one level at a time: exact where a function's
callees cost alike from every caller).  Time under no part is left out; the
caller of :func:`exclusive_times` compares the sum with the profiled total.
"""

from __future__ import annotations

import collections
import functools
import inspect
from typing import Callable

#: A function's key in :attr:`pstats.Stats.stats`: (file, first line, name).
Key = tuple[str, int, str]


def key_of(function: Callable | functools.cached_property) -> Key:
    """The pstats key of a function, a method, or a ``cached_property``'s function."""
    if isinstance(function, functools.cached_property):
        function = function.func
    code = inspect.unwrap(function).__code__
    return code.co_filename, code.co_firstlineno, code.co_name


def exclusive_times(stats: dict, parts: dict[Key, str]) -> dict[str, float]:
    """Seconds per part label: the own time of the part's functions and of every function
    called under them, less what falls under another part inside.

    Parameters
    ----------
    stats : dict
        :attr:`pstats.Stats.stats`: key -> (primitive calls, calls, own time,
        cumulative time, callers), callers: key -> the same four numbers for
        the calls from that caller.
    parts : dict
        Function key -> label (several keys may share a label).
    """
    enclosing: dict[Key, dict[str, float]] = {}

    def fractions(key: Key) -> dict[str, float]:
        """Fractions of the time ``key`` spent in its callees under each innermost part: by the
        callee time (cumulative less own) of each caller's calls of ``key``."""
        if key in parts:
            return {parts[key]: 1.0}
        if key in enclosing:
            return enclosing[key]
        enclosing[key] = {}  # a cycle: its time counts once, on the first path
        callers = stats[key][4] if key in stats else {}
        weights = {caller: max(numbers[3] - numbers[2], 0.0) for caller, numbers in callers.items()
                   if caller in stats}
        total = sum(weights.values())
        found: collections.Counter = collections.Counter()
        for caller, weight in weights.items():
            if total > 0:
                for label, fraction in fractions(caller).items():
                    found[label] += fraction * weight / total
        enclosing[key] = dict(found)
        return enclosing[key]

    spent: collections.Counter = collections.Counter()
    for key, (_, _, own, _, callers) in stats.items():
        if key in parts:
            spent[parts[key]] += own
            continue
        total = sum(numbers[2] for numbers in callers.values())
        for caller, numbers in callers.items():
            if total > 0 and caller in stats:
                for label, fraction in fractions(caller).items():
                    spent[label] += own * fraction * numbers[2] / total
    return dict(spent)

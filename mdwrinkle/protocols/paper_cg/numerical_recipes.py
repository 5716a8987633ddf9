"""Numerical Recipes' conjugate gradients, as the book wrote them (Press et al., 2nd ed., sec. 10.2-10.6).

The paper relaxes the rings after each shrink step "using the conjugate
gradient method [Numerical Recipes]" (section "Second Generation
Wrinkling").  This module is that code, routine by routine, against plain
callables ``func(p) -> float`` and ``dfunc(p) -> gradient`` (the book's
``func``/``dfunc``), so it knows nothing of the rings or of an engine:

* :func:`frprmn`: Polak-Ribiere directions (``gam = (g_new - g_old).g_new /
  g_old.g_old``, no restart, no ``max(0, .)``), one line minimization along
  each, stopped by ``2 |F_new - F_old| <= ftol (|F_new| + |F_old| + EPS)``,
  ``EPS = 1e-10`` (:data:`EPS`), or by an exactly zero gradient.
* :func:`linmin`: :func:`mnbrak` from the bracket guess ``(0, 1)`` (the
  direction vector as it stands, not normalized), then :func:`brent`
  (parabolic interpolation and golden section, ``TOL = 2e-4``).
* :func:`dlinmin`: the same bracket, then :func:`dbrent` (Brent with the
  directional derivative).

Deliberate differences from the book, all outside the arithmetic:

* Double precision (the book's C routines are ``float``).
* The second edition's ``fp = *fret`` after a line minimization (the first
  edition re-evaluated ``fp = func(p)``; the same number up to round-off).
* From the second iteration on, ``linmin``'s first evaluation, ``f1dim(0)``, is
  answered with brent's value at the last line minimum (``fret``, the book's next
  ``fp``), not evaluated again: for the book's ``f1dim`` the same number (brent
  evaluated ``func`` at the very positions ``p + xmin xi``), for a closed form the
  same to round-off; one line evaluation fewer in each iteration.  The first line
  evaluates ``f1dim(0)`` itself (the start's energy comes from ``func``, which a
  closed-form line reproduces only to round-off).
* ``frprmn`` past ``itmax`` iterations (the book's ``ITMAX = 200``) does not
  call ``nrerror``: it returns where it stopped, with
  :attr:`FrprmnResult.converged` False; the caller decides (the paper's
  stepper: :mod:`mdwrinkle.protocols.paper_cg.stepper`).  ``brent``/``dbrent`` past
  their own ``ITMAX = 100`` raise :class:`LineSearchError` (the book's
  ``nrerror``).
* The line functions ``f1dim``/``df1dim`` may be supplied by the caller
  (``line``): for the rings, a closed form of the energy along the line
  (:mod:`mdwrinkle.model.line_energy`) that gives the same values as ``func(p + x xi)``
  to round-off at a fraction of the cost.  By default they are the book's,
  ``func(p + x xi)`` and ``dfunc(p + x xi) . xi``.

The arrays may have any shape (the rings' ``(2N, 2)``); dot products are
over all elements.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from mdwrinkle.util import stop_flag

#: frprmn: guards the relative energy rule against F ~ 0.
EPS = 1e-10
#: frprmn: the book's iteration limit (it calls nrerror past it).
ITMAX = 200
#: linmin/dlinmin: fractional tolerance of the line minimum passed to brent/dbrent.
TOL = 2.0e-4
#: mnbrak: golden ratio magnification, largest parabolic magnification, guard of a zero denominator.
GOLD, GLIMIT, TINY = 1.618034, 100.0, 1.0e-20
#: brent/dbrent: iteration limit, golden section fraction, absolute tolerance near x = 0.
BRENT_ITMAX, CGOLD, ZEPS = 100, 0.3819660, 1.0e-10

#: Accepted line minimizers of :func:`frprmn` (``protocol.line_search``).
LINE_SEARCHES = ("linmin", "dlinmin")

Line = Callable[[np.ndarray, np.ndarray], tuple[Callable[[float], float], Callable[[float], float]]]


class LineSearchError(RuntimeError):
    """brent or dbrent took more than their ITMAX iterations (the book's ``nrerror``)."""


def _sign(a: float, b: float) -> float:
    """The book's ``SIGN(a, b)``: ``|a|`` with the sign of ``b``."""
    return abs(a) if b >= 0.0 else -abs(a)


def mnbrak(func: Callable[[float], float], ax: float, bx: float):
    """Bracket a minimum of ``func`` from ``ax, bx`` (the book's ``mnbrak``).

    Returns
    -------
    (ax, bx, cx, fa, fb, fc)
        ``bx`` between ``ax`` and ``cx``, ``fb <= fa`` and ``fb <= fc``.
    """
    fa, fb = func(ax), func(bx)
    if fb > fa:
        ax, bx, fa, fb = bx, ax, fb, fa
    cx = bx + GOLD * (bx - ax)
    fc = func(cx)
    while fb > fc:
        r = (bx - ax) * (fb - fc)
        q = (bx - cx) * (fb - fa)
        u = bx - ((bx - cx) * q - (bx - ax) * r) / (2.0 * _sign(max(abs(q - r), TINY), q - r))
        ulim = bx + GLIMIT * (cx - bx)
        if (bx - u) * (u - cx) > 0.0:
            fu = func(u)
            if fu < fc:
                return bx, u, cx, fb, fu, fc
            if fu > fb:
                return ax, bx, u, fa, fb, fu
            u = cx + GOLD * (cx - bx)
            fu = func(u)
        elif (cx - u) * (u - ulim) > 0.0:
            fu = func(u)
            if fu < fc:
                bx, cx, u = cx, u, u + GOLD * (u - cx)
                fb, fc, fu = fc, fu, func(u)
        elif (u - ulim) * (ulim - cx) >= 0.0:
            u = ulim
            fu = func(u)
        else:
            u = cx + GOLD * (cx - bx)
            fu = func(u)
        ax, bx, cx = bx, cx, u
        fa, fb, fc = fb, fc, fu
    return ax, bx, cx, fa, fb, fc


def brent(ax: float, bx: float, cx: float, f: Callable[[float], float], tol: float):
    """Brent's line minimization in the bracket ``(ax, bx, cx)`` (the book's ``brent``).

    Returns
    -------
    (fmin, xmin)
    """
    a, b = (ax, cx) if ax < cx else (cx, ax)
    x = w = v = bx
    fw = fv = fx = f(x)
    d = e = 0.0
    for _ in range(BRENT_ITMAX):
        xm = 0.5 * (a + b)
        tol1 = tol * abs(x) + ZEPS
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            return fx, x
        if abs(e) > tol1:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            etemp, e = e, d
            if abs(p) >= abs(0.5 * q * etemp) or p <= q * (a - x) or p >= q * (b - x):
                e = a - x if x >= xm else b - x
                d = CGOLD * e
            else:
                d = p / q
                u = x + d
                if u - a < tol2 or b - u < tol2:
                    d = _sign(tol1, xm - x)
        else:
            e = a - x if x >= xm else b - x
            d = CGOLD * e
        u = x + d if abs(d) >= tol1 else x + _sign(tol1, d)
        fu = f(u)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, w, x = w, x, u
            fv, fw, fx = fw, fx, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, w, fv, fw = w, u, fw, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    raise LineSearchError(f"Too many iterations in brent ({BRENT_ITMAX})")


def dbrent(ax: float, bx: float, cx: float, f: Callable[[float], float],
           df: Callable[[float], float], tol: float):
    """Brent's line minimization using the derivative (the book's ``dbrent``).

    Returns
    -------
    (fmin, xmin)
    """
    a, b = (ax, cx) if ax < cx else (cx, ax)
    x = w = v = bx
    fw = fv = fx = f(x)
    dw = dv = dx = df(x)
    d = e = 0.0
    for _ in range(BRENT_ITMAX):
        xm = 0.5 * (a + b)
        tol1 = tol * abs(x) + ZEPS
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            return fx, x
        if abs(e) > tol1:
            d1 = 2.0 * (b - a)
            d2 = d1
            if dw != dx:
                d1 = (w - x) * dx / (dx - dw)
            if dv != dx:
                d2 = (v - x) * dx / (dx - dv)
            u1, u2 = x + d1, x + d2
            ok1 = (a - u1) * (u1 - b) > 0.0 and dx * d1 <= 0.0
            ok2 = (a - u2) * (u2 - b) > 0.0 and dx * d2 <= 0.0
            olde, e = e, d
            if ok1 or ok2:
                if ok1 and ok2:
                    d = d1 if abs(d1) < abs(d2) else d2
                elif ok1:
                    d = d1
                else:
                    d = d2
                if abs(d) <= abs(0.5 * olde):
                    u = x + d
                    if u - a < tol2 or b - u < tol2:
                        d = _sign(tol1, xm - x)
                else:
                    e = a - x if dx >= 0.0 else b - x
                    d = 0.5 * e
            else:
                e = a - x if dx >= 0.0 else b - x
                d = 0.5 * e
        else:
            e = a - x if dx >= 0.0 else b - x
            d = 0.5 * e
        if abs(d) >= tol1:
            u = x + d
            fu = f(u)
        else:
            u = x + _sign(tol1, d)
            fu = f(u)
            if fu > fx:
                return fx, x
        du = df(u)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv, dv = w, fw, dw
            w, fw, dw = x, fx, dx
            x, fx, dx = u, fu, du
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu < fw or w == x:
                v, fv, dv = w, fw, dw
                w, fw, dw = u, fu, du
            elif fu < fv or v == x or v == w:
                v, fv, dv = u, fu, du
    raise LineSearchError(f"Too many iterations in routine dbrent ({BRENT_ITMAX})")


def plain_line(func: Callable[[np.ndarray], float], dfunc: Callable[[np.ndarray], np.ndarray]) -> Line:
    """The book's ``f1dim``/``df1dim``: ``func(p + x xi)`` and ``dfunc(p + x xi) . xi``."""

    def line(p: np.ndarray, xi: np.ndarray):
        def f1dim(x: float) -> float:
            return func(p + x * xi)

        def df1dim(x: float) -> float:
            return float(np.vdot(dfunc(p + x * xi), xi))

        return f1dim, df1dim

    return line


def _remembering(f: Callable[[float], float], x_known: float, f_known: float):
    """``f`` that answers its first call at ``x_known`` with ``f_known`` (``f(x_known)``)."""
    pending = [True]

    def remembered(x: float) -> float:
        if pending[0] and x == x_known:
            pending[0] = False
            return f_known
        return f(x)

    return remembered


def linmin(p: np.ndarray, xi: np.ndarray, line_of: Line, derivative: bool = False,
           f_at_p: float | None = None):
    """Minimize along ``xi`` from ``p`` (the book's ``linmin``, or ``dlinmin`` if ``derivative``).

    ``f_at_p``, if given, answers mnbrak's first evaluation ``f1dim(0)``: the energy at
    ``p``, which frprmn holds already (module docstring).

    Returns
    -------
    (p_new, xi_moved, fret)
        ``p + xmin xi``, ``xmin xi`` (the book replaces ``xi`` by it) and the
        energy there as brent/dbrent found it.
    """
    f1dim, df1dim = line_of(p, xi)
    if f_at_p is not None:
        f1dim = _remembering(f1dim, 0.0, f_at_p)
    ax, xx, bx, _fa, fx, _fb = mnbrak(f1dim, 0.0, 1.0)
    # brent/dbrent start by evaluating f1dim(xx), which mnbrak just did: the same number
    f1dim = _remembering(f1dim, xx, fx)
    if derivative:
        fret, xmin = dbrent(ax, xx, bx, f1dim, df1dim, TOL)
    else:
        fret, xmin = brent(ax, xx, bx, f1dim, TOL)
    moved = xi * xmin
    return p + moved, moved, fret


def dlinmin(p: np.ndarray, xi: np.ndarray, line_of: Line):
    """The book's ``dlinmin``: :func:`linmin` with :func:`dbrent`."""
    return linmin(p, xi, line_of, derivative=True)


@dataclass(frozen=True)
class FrprmnResult:
    """Where :func:`frprmn` stopped.

    Attributes
    ----------
    p : array
        The positions reached.
    fret : float
        The energy there (brent's value at the last line minimum).
    iterations : int
        Line minimizations done (the book's ``*iter``).
    converged : bool
        The ftol rule (or a zero gradient) stopped it; False: it reached ``itmax``.
    """

    p: np.ndarray
    fret: float
    iterations: int
    converged: bool


def frprmn(p: np.ndarray, func: Callable[[np.ndarray], float],
           dfunc: Callable[[np.ndarray], np.ndarray], ftol: float, itmax: int = ITMAX,
           line_search: str = "linmin", line: Line | None = None,
           start: tuple[float, np.ndarray] | None = None) -> FrprmnResult:
    """Polak-Ribiere conjugate gradients (the book's ``frprmn``).

    Parameters
    ----------
    p : array
        Start; not modified.
    func, dfunc : callables
        Energy and its gradient (not the force).
    ftol : float
        Stop when ``2 |F_new - F_old| <= ftol (|F_new| + |F_old| + EPS)``.
    itmax : int
        Iterations allowed (the book's ``ITMAX = 200``); past it the result is
        returned with ``converged = False`` instead of the book's ``nrerror``.
    line_search : {"linmin", "dlinmin"}
    line : callable, optional
        ``line(p, xi) -> (f1dim, df1dim)``; default :func:`plain_line`.
    start : (float, array), optional
        ``(func(p), dfunc(p))`` if the caller has them from one evaluation.
    """
    if line_search not in LINE_SEARCHES:
        raise ValueError(f"line_search: got {line_search!r}; accepted: one of {LINE_SEARCHES}")
    line_of = plain_line(func, dfunc) if line is None else line
    derivative = line_search == "dlinmin"
    p = np.array(p, dtype=float)
    if start is None:
        fp, xi = func(p), dfunc(p)
    else:
        fp, xi = start
    g = -np.asarray(xi, dtype=float)
    h = g.copy()
    xi = g.copy()
    fret = fp
    line_value = None  # the energy at p as the line functions gave it (none yet: p is the start)
    for its in range(1, itmax + 1):
        stop_flag.check()  # a signal leaves between two iterations (mdwrinkle.util.stop_flag)
        p, xi, fret = linmin(p, xi, line_of, derivative, f_at_p=line_value)
        line_value = fret
        if within_ftol(fret, fp, ftol):
            return FrprmnResult(p, fret, its, True)
        fp = fret
        xi = dfunc(p)
        gg = float(np.vdot(g, g))
        dgg = float(np.vdot(xi + g, xi))  # Polak-Ribiere (Fletcher-Reeves: xi . xi)
        if gg == 0.0:
            return FrprmnResult(p, fret, its, True)
        gam = dgg / gg
        g = -xi
        h = g + gam * h
        xi = h.copy()
    return FrprmnResult(p, fret, itmax, False)


def within_ftol(f_new: float, f_old: float, ftol: float) -> bool:
    """frprmn's stopping rule on two energies."""
    return 2.0 * abs(f_new - f_old) <= ftol * (abs(f_new) + abs(f_old) + EPS)


__all__ = ["EPS", "ITMAX", "LINE_SEARCHES", "TOL", "FrprmnResult", "LineSearchError", "brent",
           "dbrent", "dlinmin", "frprmn", "linmin", "mnbrak", "plain_line", "within_ftol"]

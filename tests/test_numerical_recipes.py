"""paper_cg as Numerical Recipes wrote it (mdwrinkle.protocols.paper_cg.numerical_recipes, steppers/paper_cg.py).

The reference here is a plain transcription of the book's C routines
(Press et al., Numerical Recipes in C, 2nd ed., frprmn / linmin / dlinmin /
mnbrak / brent / dbrent / f1dim / df1dim), written independently of the
module: module-level ``pcom``/``xicom``/``nrfunc`` as in the book, in-place
updates of ``p`` and ``xi``, ``SHFT`` spelled out.  It uses the same energy
and gradient callables and the same dot products, so both must agree to
round-off after any number of steps.
"""

import csv
import json

import numpy as np
import pytest

from mdwrinkle.protocols.paper_cg import numerical_recipes as nr
from mdwrinkle.model import reference
from mdwrinkle.errors import RunFailure
from mdwrinkle.model.geometry import initial_positions, seeded_noise
from mdwrinkle.config.schema import ModelParameters, default_system
from mdwrinkle.model.line_energy import RingLine
from mdwrinkle.runner.shrink_run import ShrinkRun
from mdwrinkle.protocols import make_stepper
from mdwrinkle.model.openmm_system import OpenMMRings
from helpers.tolerances import CLOSED_FORM_ENERGY_FTOLS, LINE_ENERGY_RTOL, NR_TRANSCRIPTION_ATOL

# ----------------------------------------------------------------- the book, transcribed
ITMAX, EPS, TOL = 200, 1.0e-10, 2.0e-4
GOLD, GLIMIT, TINY = 1.618034, 100.0, 1.0e-20
BITMAX, CGOLD, ZEPS = 100, 0.3819660, 1.0e-10
pcom = xicom = nrfunc = nrdfun = None


def SIGN(a, b):
    return abs(a) if b >= 0.0 else -abs(a)


def f1dim(x):
    xt = pcom + x * xicom
    return nrfunc(xt)


def df1dim(x):
    xt = pcom + x * xicom
    df = nrdfun(xt)
    return float(np.vdot(df, xicom))


def book_mnbrak(ax, bx, func):
    fa = func(ax)
    fb = func(bx)
    if fb > fa:
        dum = ax; ax = bx; bx = dum  # noqa: E702
        dum = fb; fb = fa; fa = dum  # noqa: E702
    cx = bx + GOLD * (bx - ax)
    fc = func(cx)
    while fb > fc:
        r = (bx - ax) * (fb - fc)
        q = (bx - cx) * (fb - fa)
        u = bx - ((bx - cx) * q - (bx - ax) * r) / (2.0 * SIGN(max(abs(q - r), TINY), q - r))
        ulim = bx + GLIMIT * (cx - bx)
        if (bx - u) * (u - cx) > 0.0:
            fu = func(u)
            if fu < fc:
                ax = bx; bx = u; fa = fb; fb = fu  # noqa: E702
                return ax, bx, cx, fa, fb, fc
            elif fu > fb:
                cx = u; fc = fu  # noqa: E702
                return ax, bx, cx, fa, fb, fc
            u = cx + GOLD * (cx - bx)
            fu = func(u)
        elif (cx - u) * (u - ulim) > 0.0:
            fu = func(u)
            if fu < fc:
                bx = cx; cx = u; u = cx + GOLD * (cx - bx)  # noqa: E702
                fb = fc; fc = fu; fu = func(u)  # noqa: E702
        elif (u - ulim) * (ulim - cx) >= 0.0:
            u = ulim
            fu = func(u)
        else:
            u = cx + GOLD * (cx - bx)
            fu = func(u)
        ax = bx; bx = cx; cx = u  # noqa: E702
        fa = fb; fb = fc; fc = fu  # noqa: E702
    return ax, bx, cx, fa, fb, fc


def book_brent(ax, bx, cx, f, tol):
    e = 0.0
    d = 0.0
    a = ax if ax < cx else cx
    b = ax if ax > cx else cx
    x = w = v = bx
    fw = fv = fx = f(x)
    for _iter in range(1, BITMAX + 1):
        xm = 0.5 * (a + b)
        tol1 = tol * abs(x) + ZEPS
        tol2 = 2.0 * tol1
        if abs(x - xm) <= (tol2 - 0.5 * (b - a)):
            return fx, x
        if abs(e) > tol1:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            etemp = e
            e = d
            if abs(p) >= abs(0.5 * q * etemp) or p <= q * (a - x) or p >= q * (b - x):
                e = (a - x if x >= xm else b - x)
                d = CGOLD * e
            else:
                d = p / q
                u = x + d
                if u - a < tol2 or b - u < tol2:
                    d = SIGN(tol1, xm - x)
        else:
            e = (a - x if x >= xm else b - x)
            d = CGOLD * e
        u = (x + d if abs(d) >= tol1 else x + SIGN(tol1, d))
        fu = f(u)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v = w; w = x; x = u  # noqa: E702
            fv = fw; fw = fx; fx = fu  # noqa: E702
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v = w; w = u; fv = fw; fw = fu  # noqa: E702
            elif fu <= fv or v == x or v == w:
                v = u; fv = fu  # noqa: E702
    raise RuntimeError("Too many iterations in brent")


def book_dbrent(ax, bx, cx, f, df, tol):
    e = 0.0
    d = 0.0
    a = ax if ax < cx else cx
    b = ax if ax > cx else cx
    x = w = v = bx
    fw = fv = fx = f(x)
    dw = dv = dx = df(x)
    for _iter in range(1, BITMAX + 1):
        xm = 0.5 * (a + b)
        tol1 = tol * abs(x) + ZEPS
        tol2 = 2.0 * tol1
        if abs(x - xm) <= (tol2 - 0.5 * (b - a)):
            return fx, x
        if abs(e) > tol1:
            d1 = 2.0 * (b - a)
            d2 = d1
            if dw != dx:
                d1 = (w - x) * dx / (dx - dw)
            if dv != dx:
                d2 = (v - x) * dx / (dx - dv)
            u1 = x + d1
            u2 = x + d2
            ok1 = (a - u1) * (u1 - b) > 0.0 and dx * d1 <= 0.0
            ok2 = (a - u2) * (u2 - b) > 0.0 and dx * d2 <= 0.0
            olde = e
            e = d
            if ok1 or ok2:
                if ok1 and ok2:
                    d = (d1 if abs(d1) < abs(d2) else d2)
                elif ok1:
                    d = d1
                else:
                    d = d2
                if abs(d) <= abs(0.5 * olde):
                    u = x + d
                    if u - a < tol2 or b - u < tol2:
                        d = SIGN(tol1, xm - x)
                else:
                    e = (a - x if dx >= 0.0 else b - x)
                    d = 0.5 * e
            else:
                e = (a - x if dx >= 0.0 else b - x)
                d = 0.5 * e
        else:
            e = (a - x if dx >= 0.0 else b - x)
            d = 0.5 * e
        if abs(d) >= tol1:
            u = x + d
            fu = f(u)
        else:
            u = x + SIGN(tol1, d)
            fu = f(u)
            if fu > fx:
                return fx, x
        du = df(u)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v = w; fv = fw; dv = dw  # noqa: E702
            w = x; fw = fx; dw = dx  # noqa: E702
            x = u; fx = fu; dx = du  # noqa: E702
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu < fw or w == x:
                v = w; fv = fw; dv = dw  # noqa: E702
                w = u; fw = fu; dw = du  # noqa: E702
            elif fu < fv or v == x or v == w:
                v = u; fv = fu; dv = du  # noqa: E702
    raise RuntimeError("Too many iterations in routine dbrent")


def book_linmin(p, xi, func, dfunc, derivative):
    """linmin / dlinmin: p and xi are changed in place; returns fret."""
    global pcom, xicom, nrfunc, nrdfun
    pcom = p.copy()
    xicom = xi.copy()
    nrfunc, nrdfun = func, dfunc
    ax, xx = 0.0, 1.0
    ax, xx, bx, fa, fx, fb = book_mnbrak(ax, xx, f1dim)
    if derivative:
        fret, xmin = book_dbrent(ax, xx, bx, f1dim, df1dim, TOL)
    else:
        fret, xmin = book_brent(ax, xx, bx, f1dim, TOL)
    xi *= xmin
    p += xi
    return fret


def book_frprmn(p, ftol, func, dfunc, derivative=False):
    """frprmn; p is changed in place; returns (iterations, fret)."""
    fp = func(p)
    xi = dfunc(p)
    g = -xi
    xi = g.copy()
    h = g.copy()
    for its in range(1, ITMAX + 1):
        fret = book_linmin(p, xi, func, dfunc, derivative)
        if 2.0 * abs(fret - fp) <= ftol * (abs(fret) + abs(fp) + EPS):
            return its, fret
        fp = fret
        xi = dfunc(p)
        gg = float(np.vdot(g, g))
        dgg = float(np.vdot(xi + g, xi))
        if gg == 0.0:
            return its, fret
        gam = dgg / gg
        g = -xi
        h = g + gam * h
        xi = h.copy()
    raise RuntimeError("Too many iterations in frprmn")


# ----------------------------------------------------------------- helpers
def small_system(**protocol):
    return default_system().replace(
        model={"N": 16, "R0": 3.0, "J": 0.02, "V1": 50.0, "V2": 2.0, "V3": 1.0, "bending": "bond"},
        protocol={"kind": "paper_cg", "delta": 1e-3, "max_strain": 0.05, "ftol": 1e-10,
                  "report_every": 1, **protocol},
        noise={"amplitude": 1e-3})


def start_of(system):
    m = system.model
    return initial_positions(m) + seeded_noise(2 * m.N, system.noise.amplitude, system.noise.seed, draw=0)


# ----------------------------------------------------------------- the tests
@pytest.mark.parametrize("engine", ["openmm", "reference"])
@pytest.mark.parametrize("line_search", ["linmin", "dlinmin"])
def test_paper_cg_steps_match_the_book_transcription(line_search, engine):
    """20 shrink steps of the stepper and of the transcription: the same positions."""
    system = small_system(line_search=line_search, line_energy="engine", engine=engine)
    m, p = system.model, system.protocol
    stepper = make_stepper(system, start_of(system))
    book = start_of(system)
    worked = []
    for k in range(1, 21):
        a2 = m.a2_at(k * p.delta)
        engine = stepper.engine  # the same energy and gradient as the stepper's
        its, _ = book_frprmn(book, p.ftol, lambda x, a2=a2: engine.energy(x, a2),
                             lambda x, a2=a2: -engine.forces(x, a2),
                             derivative=line_search == "dlinmin")
        report = stepper.advance(k * p.delta)
        assert report.work == its
        worked.append(its)
    assert max(worked) > 1  # the CG did more than one line minimization somewhere
    assert np.max(np.abs(stepper.positions - book)) <= NR_TRANSCRIPTION_ATOL
    assert np.max(np.abs(book - start_of(system))) > 1e-3  # and the rings did move


def test_closed_form_line_energy_is_the_engines_along_the_line():
    for bending in ("bond", "neighbor"):
        m = ModelParameters(N=40, R0=5.0, J=0.3, V1=50.0, V2=2.0, V3=30.0, bending=bending)
        x = initial_positions(m) + seeded_noise(2 * m.N, 1e-2, 3, draw=0)
        a2 = m.a2_at(0.07)
        xi = -reference.forces(x, m, a2)
        f1 = RingLine(m, a2).along(x, xi)
        rings = OpenMMRings(m, x, a2=a2, platform="Reference")
        for alpha in (0.0, 1e-4, 3e-3, 1.0, -1.618034):
            expected = reference.energy(x + alpha * xi, m, a2)
            scale = sum(abs(v) for v in reference.energy_terms(x + alpha * xi, m, a2).values()) + m.N
            assert abs(f1(alpha) - expected) <= LINE_ENERGY_RTOL * scale
            rings.set_positions(x + alpha * xi)
            assert abs(f1(alpha) - rings.energy()) <= LINE_ENERGY_RTOL * scale


@pytest.mark.parametrize("line_search", ["linmin", "dlinmin"])
def test_closed_form_line_energy_follows_the_same_branch(line_search):
    """The closed form changes only round-off, which moves where the ftol rule stops
    within the rule's own slack: same energy to a few hundred ftol, same state to
    much less than the shrink's displacement."""
    runs = [make_stepper(small_system(line_search=line_search, line_energy=kind),
                         start_of(small_system())) for kind in ("engine", "closed_form")]
    ftol = runs[0].ftol
    for k in range(1, 41):
        for stepper in runs:
            stepper.advance(k * 1e-3)
    (a, b), moved = runs, np.max(np.abs(runs[0].positions - start_of(small_system())))
    energies = [s.engine.energy(s.positions, s.a2) for s in runs]
    assert abs(energies[0] - energies[1]) <= CLOSED_FORM_ENERGY_FTOLS * ftol * abs(energies[0])
    assert np.max(np.abs(a.positions - b.positions)) <= 0.05 * moved


def test_brent_and_dbrent_find_a_known_minimum():
    f = lambda x: (x - 0.3) ** 2 * (1.0 + x * x)  # noqa: E731
    df = lambda x: 2 * (x - 0.3) * (1.0 + x * x) + 2 * x * (x - 0.3) ** 2  # noqa: E731
    ax, bx, cx, fa, fb, fc = nr.mnbrak(f, 0.0, 1.0)
    assert min(ax, cx) < bx < max(ax, cx) and fb <= fa and fb <= fc
    assert abs(nr.brent(ax, bx, cx, f, nr.TOL)[1] - 0.3) <= 2 * nr.TOL * 0.3 + 1e-9
    assert abs(nr.dbrent(ax, bx, cx, f, df, nr.TOL)[1] - 0.3) <= 2 * nr.TOL * 0.3 + 1e-9


def test_paper_cg_has_no_kicks_unless_asked(tmp_path):
    quiet = ShrinkRun(small_system(max_strain=0.002), tmp_path / "a")
    assert quiet.kick_every is None
    summary = quiet.run()
    assert summary["conventions"]["symmetry_breaking"] == "initial"
    kicked = ShrinkRun(small_system(max_strain=0.002).replace(noise={"symmetry_breaking": "kick"}),
                       tmp_path / "b")
    assert kicked.kick_every is not None
    assert kicked.run()["conventions"]["symmetry_breaking"] == "kick"


def observed_work(folder):
    with open(folder / "observables.csv") as handle:
        rows = [r for r in csv.reader(handle) if not r[0].startswith("#")]
    column = rows[0].index("work")
    return {int(r[0]): int(r[column]) for r in rows[1:]}


def test_a_step_at_itmax_stops_the_run_or_goes_on(tmp_path):
    # ftol far below round-off: frprmn never meets it, every step reaches itmax
    tight = dict(ftol=1e-30, itmax=3, max_strain=0.004)
    with pytest.raises(RunFailure, match="itmax = 3"):
        ShrinkRun(small_system(at_itmax="stop", **tight), tmp_path / "stop").run()
    summary = json.loads((tmp_path / "stop" / "summary.json").read_text())
    assert summary["status"] == "failed"
    work = observed_work(tmp_path / "stop")
    assert work[max(work)] == 3  # the failed step's iterations are in observables.csv
    on = ShrinkRun(small_system(at_itmax="continue", **tight), tmp_path / "on").run()
    assert on["status"] == "completed"
    assert on["stepper"]["steps_at_itmax"] == 4 + 1  # the 4 steps and the settling at s = 0
    assert on["stepper"]["total_iterations"] == 3 * (4 + 1)
    assert set(observed_work(tmp_path / "on").values()) - {0} == {3}

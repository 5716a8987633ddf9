"""The energy of Eq. (sim) and its terms along a line ``x + alpha xi``, in closed form in ``alpha``.

Numerical Recipes' ``linmin`` evaluates ``f1dim(alpha) = F(p + alpha xi)``
some 10-25 times per line minimization, with ``p`` and ``xi`` fixed.  Every
term of Eq. (sim) is a function of a few vectors that are linear in alpha:
a spring's vector ``d + alpha w``, a bending chord's ``c + alpha v``.  So the
squared lengths and the dot products of consecutive chords are quadratics in
alpha whose coefficients are computed once per line (:class:`RingLine`):

.. math::

    |d + \\alpha w|^2 = |d|^2 + \\alpha (2 d\\cdot w + \\alpha |w|^2),

    F(\\alpha) = \\sum_{\\rm springs} V (|d + \\alpha w| - a)^2
        - J \\sum_i \\frac{(c_i + \\alpha v_i)\\cdot(c_{i+1} + \\alpha v_{i+1})}
                           {|c_i + \\alpha v_i|\\,|c_{i+1} + \\alpha v_{i+1}|},

with the chords of ``model.bending`` (:data:`mdwrinkle.model.reference.CHORD_OFFSETS`),
plus the line energy of every term of ``[model.extra]``
(:meth:`mdwrinkle.model.terms.term.Term.line_energy`: a closed form where one
exists, else the term's own NumPy energy on the compound terms within reach
of the line).  A term that provides none is refused (:func:`check_line_energies`).
Each evaluation is then a handful of NumPy operations on arrays of length
``3N`` and ``N``, not a rebuild of every vector.  It is the same function of
alpha as the engine's energy at ``p + alpha xi``, up to round-off
(tests/test_numerical_recipes.py checks it against the NumPy reference and
the OpenMM engine, tolerance ``LINE_ENERGY_RTOL`` of tests/helpers/tolerances.py).
"""

from __future__ import annotations

import numpy as np

from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.errors import ParameterError
from mdwrinkle.model.reference import CHORD_OFFSETS
from mdwrinkle.model.terms.registry import shared_terms_of, term_class


def check_line_energies(model: ModelParameters) -> None:
    """Refuse a model with a term of ``[model.extra]`` that provides no line energy.

    Raises
    ------
    ParameterError
        Naming the first such term (``protocol.line_energy = "closed_form"`` needs one
        from every term; ``"engine"`` does not).
    """
    for name in model.extra.names:
        if not term_class(name).provides_line_energy():
            raise ParameterError(
                f"protocol.line_energy: got 'closed_form', but the term model.extra.{name} "
                "provides no energy along a line; accepted: 'engine' with this term")


def _chords(chain: np.ndarray, lo: int, hi: int) -> np.ndarray:
    return np.roll(chain, -hi, axis=0) - np.roll(chain, -lo, axis=0)


def _quadratic(d: np.ndarray, w: np.ndarray, e: np.ndarray, v: np.ndarray):
    """Coefficients of ``(d + alpha w) . (e + alpha v)``: ``(d.e, d.v + w.e, w.v)``, row by row."""
    return (np.einsum("ij,ij->i", d, e), np.einsum("ij,ij->i", d, v) + np.einsum("ij,ij->i", w, e),
            np.einsum("ij,ij->i", w, v))


class RingLine:
    """Eq. (sim) and its terms at inner rest length ``a2``, restricted to lines (module docstring).

    Parameters
    ----------
    model : ModelParameters
    a2 : float
        Inner rest length.

    Raises
    ------
    ParameterError
        If a term of ``model.extra`` provides no line energy (:func:`check_line_energies`).
    """

    def __init__(self, model: ModelParameters, a2: float):
        check_line_energies(model)
        self.terms = shared_terms_of(model)
        n = model.N
        self.n = n
        self.rest = np.concatenate([np.full(n, model.a1), np.full(n, float(a2)), np.full(n, model.a3)])
        self.stiffness = np.concatenate([np.full(n, model.V1), np.full(n, model.V2), np.full(n, model.V3)])
        self.root_stiffness = np.sqrt(self.stiffness)
        self.scaled_rest = self.root_stiffness * self.rest
        self.J = model.J
        index = np.arange(n)
        self.next = np.roll(index, -1)
        lo, hi = CHORD_OFFSETS[model.bending]
        #: bond bending: the chords are the outer springs, whose squared lengths are shared
        self.chords_are_bonds = (lo, hi) == (0, 1)
        self.chord_ends = ((index + hi) % n, (index + lo) % n)

    def _vectors(self, x: np.ndarray):
        """Spring vectors (outer bonds, inner bonds, rungs) and bending chords of ``x``."""
        n, nxt = self.n, self.next
        outer, inner = x[:n], x[n:]
        springs = np.concatenate([outer[nxt] - outer, inner[nxt] - inner, outer - inner])
        end, start = self.chord_ends
        return springs, springs[:n] if self.chords_are_bonds else outer[end] - outer[start]

    def along(self, p: np.ndarray, xi: np.ndarray):
        """``f1dim(alpha) = F(p + alpha xi)`` for fixed ``p`` and ``xi`` ((2N, 2) arrays).

        One stacked quadratic holds the squared spring lengths (3N), the dot
        products of consecutive chords (N), for the "neighbor" chords their
        squared lengths (N), and the next chord's squared length (N); the spring
        energy is ``|sqrt(V) L - sqrt(V) a|^2``.
        """
        d, c = self._vectors(p)
        w, v = self._vectors(xi)
        nxt, n = self.next, self.n
        parts = [_quadratic(d, w, d, w), _quadratic(c, v, c[nxt], v[nxt])]
        if not self.chords_are_bonds:
            parts.append(_quadratic(c, v, c, v))
        c0, c1, c2 = (np.concatenate(coefficient) for coefficient in zip(*parts))
        chords = slice(0, n) if self.chords_are_bonds else slice(4 * n, 5 * n)
        # the next chord's squared length, as a block of its own (no shift at each alpha)
        c0, c1, c2 = (np.concatenate((c, c[chords][nxt])) for c in (c0, c1, c2))
        springs, dots, next_chords = slice(0, 3 * n), slice(3 * n, 4 * n), slice(len(c0) - n, len(c0))
        root_stiffness, scaled_rest = self.root_stiffness, self.scaled_rest
        J = self.J
        extras = [term.line_energy(p, xi) for term in self.terms]

        def f1dim(alpha: float) -> float:
            values = c2 * alpha
            values += c1
            values *= alpha
            values += c0
            stretch = root_stiffness * np.sqrt(values[springs]) - scaled_rest
            lengths = np.sqrt(values[chords] * values[next_chords])
            energy = float(np.dot(stretch, stretch)) - J * float(np.dot(values[dots], 1.0 / lengths))
            for extra in extras:
                energy += extra(alpha)
            return energy

        return f1dim

    def line(self, dfunc):
        """A ``line`` for :func:`mdwrinkle.protocols.paper_cg.numerical_recipes.frprmn`: this ``f1dim``, and the
        book's ``df1dim`` from the gradient ``dfunc``."""

        def make(p: np.ndarray, xi: np.ndarray):
            def df1dim(alpha: float) -> float:
                return float(np.vdot(dfunc(p + alpha * xi), xi))

            return self.along(p, xi), df1dim

        return make

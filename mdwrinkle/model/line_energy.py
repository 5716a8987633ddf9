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


def _shifted(b: np.ndarray, k: int) -> np.ndarray:
    """Columns ``(i + k) % n`` of ``b`` ``(rows, n)``."""
    return np.concatenate((b[:, k:], b[:, :k]), axis=1) if k else b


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

    Notes
    -----
    Every quadratic is a dot product ``(l + alpha l') . (r + alpha r')``; its rows are
    the springs (outer bonds, inner bonds, rungs: ``3N``, each with itself), the
    consecutive chords (``N``: chord ``i`` with chord ``i + 1``), for the "neighbor"
    chords their squared lengths (``N``), and the next chord's squared length (``N``).
    :meth:`along` holds ``p`` and ``xi`` component first, ``(x, y, xi_x, xi_y)`` by
    particle, so that each operation runs along a row of ``2N`` to ``6N`` numbers.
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
        self.chord_offsets = CHORD_OFFSETS[model.bending]
        #: bond bending: the chords are the outer springs, whose squared lengths are shared
        self.chords_are_bonds = self.chord_offsets == (0, 1)
        self.springs, self.dots = slice(0, 3 * n), slice(3 * n, 4 * n)
        self.chords = slice(0, n) if self.chords_are_bonds else slice(4 * n, 5 * n)
        rows = 5 * n if self.chords_are_bonds else 6 * n
        self.next_chords = slice(rows - n, rows)

    def _coefficients(self, p: np.ndarray, xi: np.ndarray):
        """``(c0, c1, c2)``: every quadratic's coefficients of ``alpha^0, alpha^1, alpha^2`` (class Notes)."""
        n = self.n
        b = np.concatenate((p.T, xi.T))   # (4, 2N): x, y, xi_x, xi_y
        # the next particle of the same chain, outer then inner
        following = np.concatenate((b[:, 1:n], b[:, :1], b[:, n + 1:], b[:, n:n + 1]), axis=1)
        bonds = following - b
        rungs = b[:, :n] - b[:, n:]
        if self.chords_are_bonds:
            chords, squared = bonds[:, :n], []
        else:
            lo, hi = self.chord_offsets
            outer = b[:, :n]
            chords = _shifted(outer, hi % n) - _shifted(outer, lo % n)
            squared = [chords]
        next_chords = _shifted(chords, 1)
        left = np.concatenate([bonds, rungs, chords] + squared + [next_chords], axis=1)
        right = np.concatenate([bonds, rungs, next_chords] + squared + [next_chords], axis=1)
        products = left * right
        cross = left[:2] * right[2:]
        cross += left[2:] * right[:2]
        return products[0] + products[1], cross[0] + cross[1], products[2] + products[3]

    def along(self, p: np.ndarray, xi: np.ndarray):
        """``f1dim(alpha) = F(p + alpha xi)`` for fixed ``p`` and ``xi`` ((2N, 2) arrays).

        One stacked quadratic (class Notes) holds the squared spring lengths, the
        dot products of consecutive chords and the squared chord lengths; the
        spring energy is ``|sqrt(V) L - sqrt(V) a|^2``.
        """
        c0, c1, c2 = self._coefficients(p, xi)
        root_stiffness, scaled_rest = self.root_stiffness, self.scaled_rest
        J = self.J
        extras = [term.line_energy(p, xi) for term in self.terms]
        # work space, and its views: each alpha allocates nothing
        values = np.empty_like(c0)
        springs, dots = values[self.springs], values[self.dots]
        chords, next_chords = values[self.chords], values[self.next_chords]
        stretch, lengths = np.empty(3 * self.n), np.empty(self.n)

        def f1dim(alpha: float) -> float:
            np.multiply(c2, alpha, out=values)
            np.add(values, c1, out=values)
            np.multiply(values, alpha, out=values)
            np.add(values, c0, out=values)
            np.sqrt(springs, out=stretch)
            np.multiply(stretch, root_stiffness, out=stretch)
            np.subtract(stretch, scaled_rest, out=stretch)
            np.multiply(chords, next_chords, out=lengths)
            np.sqrt(lengths, out=lengths)
            energy = float(np.dot(stretch, stretch)) - J * float(np.dot(dots, np.reciprocal(lengths, out=lengths)))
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

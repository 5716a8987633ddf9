"""mdwrinkle: simulation and theory of the wrinkling of a bilayer membrane.

Reproduces and extends Concha et al., "Wrinkling of a bilayer membrane": the
two-chain discrete model of Eq. (sim), relaxed quasi-statically with OpenMM, a
NumPy reference implementation that validates it, the paper's continuum theory
(Eqs. 1-13) and the exact linear stability of the discrete rings.
"""

__version__ = "0.2.0"

"""The first bifurcation of the circular state, weakly nonlinear: sub- or supercritical.

Past the linear onset ``(s_c, n_c)`` of :func:`mdwrinkle.theory.stability.linear_onset`
the circle of Eq. (sim) is unstable to the mode ``n_c``.  Whether a
small-amplitude wrinkled equilibrium branches off it (a *supercritical*
pitchfork, amplitude ``a ~ sqrt(s - s_c)``) or not (*subcritical*: the
branch bends back below ``s_c`` and the rings jump to a far state) is decided
by the quartic term of the energy along the critical mode, once every other
degree of freedom has relaxed.  This module computes it (a centre-manifold,
or Landau, reduction):

.. math::

    E(x_0 + a V + a^2 W + \\dots) = E_0 + q(s)\\, a^2 + C_4\\, a^4 + O(a^5),
    \\qquad q(s) = \\tfrac12 V^T H(s) V \\approx q'(s_c)\\,(s - s_c),

    C_4 = \\tfrac{1}{24} E^{(4)}[V,V,V,V] + \\tfrac14\\, r \\cdot W, \\qquad
    H W = -\\tfrac12 r, \\quad r = E^{(3)}[V,V,\\cdot\\,],

with ``x_0`` the circular equilibrium at ``s_c``
(:func:`~mdwrinkle.theory.stability.circular_equilibrium`), ``H`` the Hessian
there and ``V`` the critical mode (:func:`critical_mode`).

Convention (:data:`AMPLITUDE_CONVENTION`): ``a`` is the amplitude of the
*outer chain's radial displacement* ``a cos(n_c phi_j)`` of particle ``j``
(the quantity the spectra of a run report for mode ``n_c``); ``V`` is the
critical eigenvector scaled so.  ``W``, the second-order response, lives in
the harmonics ``0`` (breathing) and ``2 n_c`` only (products of two
harmonics ``n_c``), so it is solved in that subspace.  On the supercritical
side (``C_4 > 0``, ``q' < 0``) the branch is ``a(s) = A sqrt(s - s_c)``
with ``A = sqrt(-q'(s_c) / (2 C_4))``.

Every derivative is a central finite difference of the NumPy reference
forces (:func:`mdwrinkle.model.reference.forces`, Eq. sim with its
``[model.extra]`` terms), with Richardson extrapolation; the difference
between the two step sizes is reported as the uncertainty of ``C_4``.  A
cubic term ``E^{(3)}[V,V,V]`` is zero by symmetry unless ``3 n_c`` is a
multiple of N (then the bifurcation is transcritical, reported as such).
:func:`constrained_energy` is the independent check: the energy with the
critical amplitude held fixed and every other degree of freedom minimized.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mdwrinkle.config.schema import ModelParameters
from mdwrinkle.errors import ParameterError
from mdwrinkle.model import reference
from mdwrinkle.model.geometry import ring
from mdwrinkle.theory.stability import circular_equilibrium, linear_onset, lowest_mode

__all__ = ["AMPLITUDE_CONVENTION", "LandauExpansion", "circular_state", "constrained_energy",
           "critical_mode", "landau_expansion"]

#: What the amplitude ``a`` of :class:`LandauExpansion` measures.
AMPLITUDE_CONVENTION = ("a = amplitude of the outer chain's radial displacement a cos(n_c phi_j) "
                        "of particle j, in the paper's length unit; E = E0 + q(s) a^2 + C4 a^4")

#: Finite-difference step along the critical mode, as a fraction of the rung length a3
#: (halved once for the Richardson extrapolation).
MODE_STEP = 0.002

#: Finite-difference step of the Hessian products, as a fraction of a3.
HESSIAN_STEP = 1e-5

#: Strain step of ``q'(s_c)``, as a fraction of ``s_c``.
STRAIN_STEP = 1e-4

#: ``|C4|`` below this many uncertainties leaves the kind undecided.
DECISIVE = 3.0


def circular_state(model: ModelParameters, strain: float) -> np.ndarray:
    """The circular equilibrium of Eq. (sim) at ``strain`` as ``(2N, 2)`` positions
    (particle 0 of both chains on the x axis)."""
    r1, r2 = circular_equilibrium(model, strain)
    return np.vstack((ring(r1, model.N), ring(r2, model.N)))


def _local_frames(model: ModelParameters) -> tuple[np.ndarray, np.ndarray]:
    """Unit radial and tangential vectors ``(N, 2)`` of the cells."""
    phi = 2.0 * np.pi * np.arange(model.N) / model.N
    radial = np.column_stack((np.cos(phi), np.sin(phi)))
    return radial, np.column_stack((-radial[:, 1], radial[:, 0]))


def _field(model: ModelParameters, local: np.ndarray) -> np.ndarray:
    """Cartesian ``(2N, 2)`` field from local ``(N, 4)`` amplitudes (outer radial, outer
    tangential, inner radial, inner tangential)."""
    radial, tangential = _local_frames(model)
    outer = local[:, 0, None] * radial + local[:, 1, None] * tangential
    inner = local[:, 2, None] * radial + local[:, 3, None] * tangential
    return np.vstack((outer, inner))


def critical_mode(model: ModelParameters, strain: float, mode: int,
                  quadrature: bool = False) -> np.ndarray:
    """The lowest eigenvector of mode ``mode`` at ``strain`` as a real ``(2N, 2)`` field,
    scaled so that the outer chain's radial displacement is ``cos(mode phi_j)`` (with
    ``quadrature``: its partner, ``sin(mode phi_j)``, the pattern shifted by a quarter
    wavelength).

    Raises
    ------
    ParameterError
        If the mode has no outer radial displacement (it cannot be read as a wrinkle).
    """
    _, vector = lowest_mode(model, strain, mode)
    if abs(vector[0]) < 1e-12:
        raise ParameterError(f"mode {mode}: its eigenvector moves the outer chain only "
                             "tangentially; no wrinkle amplitude to expand in")
    phase = np.exp(1j * 2.0 * np.pi * mode * np.arange(model.N) / model.N)
    local = (vector[None, :] / vector[0].real * phase[:, None] * (-1j if quadrature else 1.0)).real
    return _field(model, local)


def _forces(model: ModelParameters, a2: float):
    return lambda x: reference.forces(x, model, a2)


def _hessian_product(forces, x: np.ndarray, v: np.ndarray, h: float) -> np.ndarray:
    """``H v`` by central differences of the forces (``H = -dF/dx``)."""
    return -(forces(x + h * v) - forces(x - h * v)) / (2.0 * h)


def _harmonic_basis(model: ModelParameters, harmonics) -> np.ndarray:
    """Orthonormal real fields ``(K, 2N, 2)`` spanning the given harmonics of every local
    degree of freedom (cosine and sine)."""
    phi = 2.0 * np.pi * np.arange(model.N) / model.N
    fields = []
    for m in sorted(set(harmonics)):
        shapes = [np.cos(m * phi)] + ([np.sin(m * phi)] if 0 < m and 2 * m != model.N else [])
        for shape in shapes:
            for dof in range(4):
                local = np.zeros((model.N, 4))
                local[:, dof] = shape
                fields.append(_field(model, local))
    basis = np.array(fields).reshape(len(fields), -1)
    q, _ = np.linalg.qr(basis.T)
    return q.T.reshape(len(fields), 2 * model.N, 2)


def _folded(m: int, n: int) -> int:
    """Harmonic ``m`` folded into ``0 .. N/2``."""
    m %= n
    return min(m, n - m)


@dataclass(frozen=True)
class LandauExpansion:
    """The energy along the critical mode to quartic order (see the module docstring).

    Attributes
    ----------
    onset_strain : float
        ``s_c``.
    mode : int
        ``n_c``.
    quadratic_slope : float
        ``q'(s_c)``: ``q(s) = q'(s_c) (s - s_c)``, negative past the onset.
    cubic : float
        ``E^(3)[V,V,V] / 6``: zero by symmetry unless ``3 n_c`` is a multiple of N.
    quartic : float
        ``C4`` (energy per length^4).
    slaved_quartic : float
        The slaved modes' part of ``C4``, ``r . W / 4 <= 0`` (``C4`` minus the bare
        ``E^(4) / 24`` along the unrelaxed mode).
    quartic_uncertainty : float
        Change of ``C4`` between the two finite-difference steps.
    kind : str
        ``"supercritical"`` (``C4 > 0``), ``"subcritical"`` (``C4 < 0``), ``"transcritical"``
        (a cubic term) or ``"undecided"`` (``|C4|`` within :data:`DECISIVE` uncertainties).
    amplitude_prefactor : float or None
        ``A`` of ``a(s) = A sqrt(s - s_c)`` on the supercritical side; None otherwise.
    convention : str
        :data:`AMPLITUDE_CONVENTION`.
    """

    onset_strain: float
    mode: int
    quadratic_slope: float
    cubic: float
    quartic: float
    slaved_quartic: float
    quartic_uncertainty: float
    kind: str
    amplitude_prefactor: float | None
    convention: str = AMPLITUDE_CONVENTION

    def amplitude(self, strain: float) -> float:
        """The branch's amplitude ``A sqrt(s - s_c)`` at ``strain`` (supercritical only; 0
        before the onset)."""
        if self.amplitude_prefactor is None:
            raise ValueError(f"a {self.kind} bifurcation has no small-amplitude branch past s_c")
        return self.amplitude_prefactor * math.sqrt(max(0.0, strain - self.onset_strain))

    def energy(self, amplitude: float, strain: float) -> float:
        """``q(s) a^2 + C3 a^3 + C4 a^4``, the energy above the circle at ``strain``."""
        q = self.quadratic_slope * (strain - self.onset_strain)
        return q * amplitude ** 2 + self.cubic * amplitude ** 3 + self.quartic * amplitude ** 4

    def as_json(self) -> dict:
        """Plain values, for ``mdwrinkle stability --nonlinear --json``."""
        return {"onset_strain": self.onset_strain, "mode": self.mode,
                "quadratic_slope": self.quadratic_slope, "cubic": self.cubic,
                "quartic": self.quartic, "slaved_quartic": self.slaved_quartic,
                "quartic_uncertainty": self.quartic_uncertainty,
                "kind": self.kind, "amplitude_prefactor": self.amplitude_prefactor,
                "convention": self.convention}


def _quartic_terms(model: ModelParameters, strain: float, mode: int, step: float):
    """``(C3, E4/24, r.W/4)`` with the mode-direction finite differences at ``step`` (a length):
    the cubic term, the bare quartic term and the slaved modes' contribution."""
    a2 = model.a2_at(strain)
    forces = _forces(model, a2)
    x0 = circular_state(model, strain)
    v = critical_mode(model, strain, mode)

    def slope(eps):  # dE/da along the mode
        return -float(np.sum(forces(x0 + eps * v) * v))

    h = step
    e3 = (slope(h) - 2.0 * slope(0.0) + slope(-h)) / h ** 2
    e4 = (slope(2 * h) - 2.0 * slope(h) + 2.0 * slope(-h) - slope(-2 * h)) / (2.0 * h ** 3)
    # r = E3[V, V, .] = -d^2 F / da^2, projected on the harmonics 0 and 2n it lives in
    r = -(forces(x0 + h * v) + forces(x0 - h * v) - 2.0 * forces(x0)) / h ** 2
    basis = _harmonic_basis(model, (0, _folded(2 * mode, model.N)))
    flat = basis.reshape(len(basis), -1)
    hessian_step = HESSIAN_STEP * model.a3
    columns = np.array([_hessian_product(forces, x0, b, hessian_step).ravel() for b in basis])
    restricted = 0.5 * (flat @ columns.T + columns @ flat.T)
    r_sub = flat @ r.ravel()
    values, vectors = np.linalg.eigh(restricted)
    keep = np.abs(values) > 1e-9 * np.max(np.abs(values))  # the rigid rotation is exactly 0
    w_sub = -0.5 * vectors[:, keep] @ ((vectors[:, keep].T @ r_sub) / values[keep])
    return e3 / 6.0, e4 / 24.0, 0.25 * float(r_sub @ w_sub)


def _quadratic(model: ModelParameters, strain: float, v: np.ndarray) -> float:
    """``q(s) = V^T H(s) V / 2`` at the circular equilibrium of ``strain``."""
    forces = _forces(model, model.a2_at(strain))
    x0 = circular_state(model, strain)
    return 0.5 * float(np.sum(v * _hessian_product(forces, x0, v, HESSIAN_STEP * model.a3)))


def landau_expansion(model: ModelParameters, max_strain: float = 0.99,
                     onset: tuple[float, int] | None = None) -> LandauExpansion:
    """The weakly nonlinear expansion of the first bifurcation of the circle (module docstring).

    Parameters
    ----------
    model : ModelParameters
    max_strain : float
        Where the linear onset is searched (:func:`~mdwrinkle.theory.stability.linear_onset`).
    onset : (float, int), optional
        ``(s_c, n_c)`` when already known.

    Raises
    ------
    ParameterError
        If the circle has no onset up to ``max_strain``, or its first mode is the
        breathing ``n = 0`` or a translation ``n = 1``.
    """
    if onset is None:
        prediction = linear_onset(model, max_strain)
        if prediction.onset_strain is None:
            raise ParameterError(f"max_strain: the circular state is linearly stable up to "
                                 f"{max_strain:g}; no bifurcation to expand")
        onset = (prediction.onset_strain, prediction.mode)
    strain, mode = float(onset[0]), int(onset[1])
    if mode < 2:
        raise ParameterError(f"mode {mode}: the first unstable mode is not a wrinkle (n >= 2)")
    step = MODE_STEP * model.a3
    cubic, bare_coarse, slaved_coarse = _quartic_terms(model, strain, mode, step)
    _, bare_fine, slaved_fine = _quartic_terms(model, strain, mode, step / 2.0)
    coarse, fine = bare_coarse + slaved_coarse, bare_fine + slaved_fine
    quartic = fine + (fine - coarse) / 3.0  # Richardson: the error is O(step^2)
    slaved = slaved_fine + (slaved_fine - slaved_coarse) / 3.0
    uncertainty = abs(fine - coarse)
    v = critical_mode(model, strain, mode)
    ds = STRAIN_STEP * strain
    slope = (_quadratic(model, strain + ds, v) - _quadratic(model, strain - ds, v)) / (2.0 * ds)
    if 3 * mode % model.N == 0 and abs(cubic) > 0:
        kind = "transcritical"
    elif abs(quartic) <= DECISIVE * uncertainty:
        kind = "undecided"
    else:
        kind = "supercritical" if quartic > 0 else "subcritical"
    prefactor = (math.sqrt(-slope / (2.0 * quartic))
                 if kind == "supercritical" and slope < 0 else None)
    return LandauExpansion(onset_strain=strain, mode=mode, quadratic_slope=slope, cubic=cubic,
                           quartic=quartic, slaved_quartic=slaved,
                           quartic_uncertainty=uncertainty, kind=kind,
                           amplitude_prefactor=prefactor)


def constrained_energy(model: ModelParameters, strain: float, mode: int, amplitude: float,
                       gtol: float = 1e-11, max_iterations: int = 200) -> tuple[float, np.ndarray]:
    """The energy above the circle with the critical amplitude held at ``amplitude``.

    The outer chain's radial ``cos(mode phi)`` amplitude is held at ``amplitude`` and its
    ``sin`` amplitude at 0 (two linear constraints); every other degree of freedom is
    relaxed by Newton's method on the constraints' complement, with the Hessian from
    finite differences of the reference forces (dense: meant for checks, N of a few
    hundred).  The independent check of :func:`landau_expansion`.

    Returns
    -------
    (energy, positions)
        ``E - E(circle)`` at the constrained minimum, and the positions there.
    """
    a2 = model.a2_at(strain)
    forces = _forces(model, a2)
    x0 = circular_state(model, strain)
    n = model.N
    phi = 2.0 * np.pi * np.arange(n) / n
    radial, _ = _local_frames(model)
    constraints = np.zeros((2, 2 * n, 2))
    constraints[0, :n] = (2.0 / n) * np.cos(mode * phi)[:, None] * radial
    constraints[1, :n] = (2.0 / n) * np.sin(mode * phi)[:, None] * radial
    flat_c = constraints.reshape(2, -1)
    _, _, vh = np.linalg.svd(flat_c)
    q = vh[2:].T  # orthonormal complement of the constraints
    v = critical_mode(model, strain, mode)
    start = x0 + amplitude * v
    z = np.zeros(q.shape[1])
    step = HESSIAN_STEP * model.a3
    for _ in range(max_iterations):
        x = start + (q @ z).reshape(x0.shape)
        gradient = -q.T @ forces(x).ravel()
        if np.max(np.abs(gradient)) < gtol:
            break
        columns = np.array([_hessian_product(forces, x, (q[:, k]).reshape(x0.shape), step).ravel()
                            for k in range(q.shape[1])])
        hessian = q.T @ columns.T
        hessian = 0.5 * (hessian + hessian.T)
        values, vectors = np.linalg.eigh(hessian)
        floor = 1e-10 * np.max(np.abs(values))
        keep = values > floor  # rigid motions (zero) are left where they are
        z = z - vectors[:, keep] @ ((vectors[:, keep].T @ gradient) / values[keep])
    else:
        raise ParameterError(f"amplitude {amplitude!r}: the constrained minimization did not "
                             f"converge in {max_iterations} Newton steps")
    x = start + (q @ z).reshape(x0.shape)
    return reference.energy(x, model, a2) - reference.energy(x0, model, a2), x

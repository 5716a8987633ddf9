"""Every tolerance of the parity tests, and why it is what it is.

All computations compared here are in double precision (NumPy; OpenMM's
Reference platform; OpenMM's CPU platform, which runs HarmonicBondForce and
CustomCompoundBondForce through its double-precision reference kernels).
They differ only in the order of floating-point operations, so they agree to
a few ulps per term times the number of terms; the tolerances below leave
about three orders of magnitude of margin over the largest deviation seen,
and stay eight or more orders below any modelling error they are meant to
catch (a factor 2 in k, a wrong neighbour index, a sign error are O(1)
relative errors at the large perturbations).
"""

#: Energy by term, OpenMM vs reference: relative to the scale
#: ``sum |term| + N`` (the N absorbs the constant N J that OpenMM carries in
#: the bending group and subtracts again; its round-off is ~N * 1e-16).
#: Seen: <= 1e-15 relative.
ENERGY_RTOL = 1e-11

#: Forces, OpenMM vs reference: max |dF| relative to ``max |F| + 1``
#: (the +1 keeps the check meaningful at the perfect ring, where F = 0).
#: Seen: ~1e-15.
FORCE_RTOL = 1e-10

#: Reference forces vs central finite differences of the reference energy,
#: step ``FD_STEP``: truncation ~ h^2 |F''| ~ 1e-12 * V, round-off
#: ~ eps |E| / h ~ 1e-16 * 1e2 / 1e-6 = 1e-8; so 1e-6 relative to max |F| + 1.
FD_STEP = 1e-6
FD_RTOL = 1e-6

#: The perfect ring: stretching energies vanish up to (N eps a)^2 V ~ 1e-27;
#: the bending energy -N J cos(2 pi / N) up to N eps.
PERFECT_RING_STRETCH_ATOL = 1e-20
PERFECT_RING_BENDING_RTOL = 1e-12

#: Forces at the perfect ring are round-off: 2 V |dL| with |dL| ~ eps R0 ~ 3e-14
#: for R0 = 150, times the few terms per particle, i.e. ~1e-11 at N = 1000.
PERFECT_RING_FORCE_ATOL = 1e-9

#: paper_cg's frprmn (mdwrinkle.protocols.paper_cg.numerical_recipes) against the book's routines
#: transcribed in tests/test_numerical_recipes.py: the same arithmetic on the
#: same energy and gradient callables, so the same positions bit for bit
#: (seen: 0); any change of an operation's order shows up at ~1e-16 and, since
#: brent's last comparisons are between energies that differ at round-off,
#: grows to ~TOL * step ~ 1e-8 within a few steps, far above this bound.
NR_TRANSCRIPTION_ATOL = 1e-12

#: The energy along a line in closed form (mdwrinkle.model.line_energy) vs the engines'
#: energy at p + alpha xi, relative to sum |term| + N as ENERGY_RTOL: the same
#: sums in another order.  Seen: <= 3e-16 relative.
LINE_ENERGY_RTOL = 1e-12

#: paper_cg with the closed-form line energy vs with the engine's f1dim, 40
#: steps: round-off changes brent's last comparisons, so each run stops where
#: the ftol rule lets it, a little short of the minimum; their energies differ
#: by this many ftol relative (seen: 8 and 15 for linmin and dlinmin).  A wrong
#: term in the closed form is an O(1) relative error.
CLOSED_FORM_ENERGY_FTOLS = 500

#: Events of one run on OpenMM CPU (single-precision forces) vs Reference
#: (double): the platforms must give the same events within 1e-4 of strain.
#: The tiny run's grid (delta = 1e-3) is coarser, so this means the same step.
PLATFORM_EVENT_STRAIN = 1e-4

#: Reference forces of the [model.extra] terms vs central differences of the
#: reference energy (step FD_STEP): the WCA repulsion's energy reaches ~1e2 and
#: its third derivative ~eps sigma^-3 x^12 ~ 1e4 at the crowded test states, so
#: truncation ~ FD_STEP^2 * 1e4 = 1e-8 and round-off ~ eps 1e2 / FD_STEP = 2e-8,
#: relative to max |F| + 1 ~ 1e2: 1e-6 leaves 1e3 of margin over both.
EXTRA_FD_RTOL = 1e-6

#: Banded Hessian with the extra terms vs central differences (step 1e-6) of the
#: reference forces: the excluded volume's blocks are themselves central
#: differences of its analytic gradient (step 1e-5 sigma), truncation ~ (2e-6)^2
#: |F'''| relative; the two together ~1e-8 of the largest entry (seen: see test);
#: 1e-6 relative to the largest entry, far below the O(1) error of a missing
#: block, which the test checks is there.
EXTRA_HESSIAN_RTOL = 1e-6

#: Events of one protocol on the OpenMM engine vs the NumPy reference engine:
#: the two differ by round-off only (FORCE_RTOL), far below the strain grid
#: (delta >= 1e-3 in those tests), so the same step fires; 1e-4 of strain, as
#: between the platforms (PLATFORM_EVENT_STRAIN).
EVENT_STRAIN_ATOL = 1e-4

#: Explicit Euler positions, OpenMM CustomIntegrator vs NumPy, no noise, after
#: ~800 steps: round-off (1e-16 relative per force) amplified by the unstable
#: modes' growth exp(sigma t), sigma < 0.1, t < 2, on positions ~5: ~1e-13; the
#: test also checks the rings moved 1e3 times more than this.
ENGINE_TRAJECTORY_ATOL = 1e-9

#: The excluded volume's line energy in closed form (e = q - a, u = b - a set up once per
#: line as e + alpha de, u + alpha du) against its energy evaluated at x + alpha xi, relative:
#: the two round differently, each with an absolute error ~ eps |alpha xi| in e, which the
#: energy ~ (sigma/r)^12 turns into ~ 12 eps |alpha xi| / r relative.  The test's lines move
#: particles by up to 2e6 (|alpha xi|, from the forces of a crowded start) near r ~ 0.1:
#: seen 2.9e-11.  (CG lines move them by < 1e-2: round-off.)
EV_LINE_RTOL = 1e-10

"""A protocol written only against the Stepper interface, for tests/test_architecture.py.

The rings sit on the circular equilibrium of each strain (closed form) with a
prescribed radial wrinkle of mode ``MODE`` whose amplitude grows linearly
from ``ONSET`` on, so the first generation must fire where the amplitude
passes ``onset_fraction * a3``.
"""

import numpy as np

from mdwrinkle.model import reference
from mdwrinkle.model.geometry import ring
from mdwrinkle.theory.stability import circular_equilibrium
from mdwrinkle.protocols.stepper import StepReport, Stepper

MODE = 7
ONSET = 0.0045  # amplitude 0.0025 at step 7, 0.0035 at step 8: threshold 0.003 between
GROWTH = 1.0  # amplitude per unit strain past ONSET


def amplitude(strain):
    return max(0.0, strain - ONSET) * GROWTH


class PrescribedWrinkleStepper(Stepper):
    kind = "prescribed"
    work_unit = "nothing"
    takes_kicks = False

    def __init__(self, system, start):
        super().__init__(system, start)
        self._strain = 0.0
        self._positions = self._shape(0.0)

    def _shape(self, strain):
        r1, r2 = circular_equilibrium(self.model, strain)
        phi = 2 * np.pi * np.arange(self.model.N) / self.model.N
        radial = amplitude(strain) * np.cos(MODE * phi)
        outer = ring(r1, self.model.N) * (1 + radial / r1)[:, None]
        inner = ring(r2, self.model.N) * (1 + radial / r2)[:, None]
        return np.vstack((outer, inner))

    @property
    def positions(self):
        return self._positions

    @property
    def strain(self):
        return self._strain

    def energy_terms(self):
        return reference.energy_terms(self._positions, self.model, self.a2)

    def advance(self, strain, kick=None):
        self._strain, self._positions = float(strain), self._shape(strain)
        return StepReport(strain=self._strain, rms_force=0.0, max_force=0.0, work=0)

    def state(self):
        return {"strain": np.array(self._strain)}

    def restore(self, state):
        self._strain = float(state["strain"])
        self._positions = self._shape(self._strain)

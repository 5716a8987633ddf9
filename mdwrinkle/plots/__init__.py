"""Figures: of a run folder (:mod:`mdwrinkle.plots.run`) and of the theory modules.

Computation lives in the theory and run modules; this package only draws.
"""

from mdwrinkle.plots.run import draw_rings, plot_run

__all__ = ["draw_rings", "plot_run"]

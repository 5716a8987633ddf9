"""What the analysis scripts share.

* :mod:`~analysis.lib.paths`: the repository, the output folder, the committed figures;
* :mod:`~analysis.lib.common`: the figure scripts' readings of the model, arguments, cached
  sweeps, fits and figure saving;
* :mod:`~analysis.lib.fig5_sweeps`, :mod:`~analysis.lib.rate_onset`,
  :mod:`~analysis.lib.localization`: what several figure scripts compute alike;
* engines and baselines: :mod:`~analysis.lib.lammps`, :mod:`~analysis.lib.finite_rate_engines`,
  :mod:`~analysis.lib.quasistatic_engines`, :mod:`~analysis.lib.scipy_baseline`;
* measuring: :mod:`~analysis.lib.openmm_platforms` (which platforms are usable),
  :mod:`~analysis.lib.timing`, :mod:`~analysis.lib.machine`;
* reporting: :mod:`~analysis.lib.tables` (the one markdown table writer).
"""

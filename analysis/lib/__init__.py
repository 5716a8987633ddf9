"""What the analysis scripts share.

* :mod:`~analysis.lib.paths`: the repository, the output folder, the committed figures;
* the figure scripts: :mod:`~analysis.lib.common` (their command line, output folder, cached
  sweeps and clock), :mod:`~analysis.lib.readings` (the readings of Eq. (sim) they compare
  and the paper's numbers), :mod:`~analysis.lib.plotting` (figures and saving them),
  :mod:`~analysis.lib.fits` (power laws);
* :mod:`~analysis.lib.fig5_sweeps`, :mod:`~analysis.lib.rate_onset`,
  :mod:`~analysis.lib.localization`: what several figure scripts compute alike;
* engines and baselines: :mod:`~analysis.lib.lammps`, :mod:`~analysis.lib.finite_rate_engines`,
  :mod:`~analysis.lib.quasistatic_engines`, :mod:`~analysis.lib.scipy_baseline`;
* measuring: :mod:`~analysis.lib.openmm_platforms` (which platforms are usable),
  :mod:`~analysis.lib.timing`, :mod:`~analysis.lib.machine`,
  :mod:`~analysis.lib.profile_parts` (profiled time by part),
  :mod:`~analysis.lib.single_thread_blas`;
* reporting: :mod:`~analysis.lib.tables` (the one markdown table writer),
  :mod:`~analysis.lib.benchmark_report` (the frame of a benchmark's report).
"""

"""The analysis of mdwrinkle: the scripts behind REPORT.md and BENCHMARK.md.

Each script is a module run from the repository root, ``python -m analysis.NAME``
(``--tiny``, ``--quick`` or the full mode; ``--out DIR``).  What scripts share
(engines and baselines, platform probing, timing, machine facts, tables, the
figure scripts' readings and sweeps) is in :mod:`analysis.lib`, under public names.
"""

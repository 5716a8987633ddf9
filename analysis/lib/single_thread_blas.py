"""Importing this module limits BLAS to one thread; import it before NumPy.

SciPy's L-BFGS-B calls BLAS on tiny matrices, and on a small machine shared with
other jobs a multi-threaded OpenBLAS made each of its iterations many times
slower (analysis/BENCHMARK.md).  The benchmarks import this first, so that
every method is timed with the same single-threaded BLAS; a variable already
set is kept.
"""

import os

#: The variables that set the threads of OpenBLAS, OpenMP and MKL.
VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")

for _variable in VARIABLES:
    os.environ.setdefault(_variable, "1")

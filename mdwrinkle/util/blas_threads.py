"""One BLAS thread around sequential linear algebra (threadpoolctl, when installed).

On the shared 2 cores, OpenBLAS's threads only spin around the small dense and
banded factorizations of the theory (a 400 x 400 ``eigh`` took 1.1 s with the
default threads under load and 0.03 s with one; analysis/BENCHMARK.md measures
the same for the banded Cholesky of the steppers).
"""

from __future__ import annotations

import contextlib

try:  # optional
    from threadpoolctl import ThreadpoolController
except ImportError:  # pragma: no cover - depends on the environment
    ThreadpoolController = None

__all__ = ["one_blas_thread"]

_CONTROLLER = []


def one_blas_thread():
    """A context limiting BLAS to one thread (threadpoolctl), or a no-op without it."""
    if ThreadpoolController is None:
        return contextlib.nullcontext()
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")

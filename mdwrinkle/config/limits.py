"""The size limit: a system too large for the memory is refused before any allocation.

:func:`check_memory` runs when a :class:`~mdwrinkle.config.schema.SystemParameters`
is built.  The estimate (:func:`estimated_memory_bytes`) is linear in
``model.N`` and in the rows and frames a run keeps, from measured peaks; the
limit is ``MDWRINKLE_MAX_MEMORY_GIB`` GiB (default 4).
"""

from __future__ import annotations

import math
import os

from mdwrinkle.errors import ParameterError

__all__ = ["DEFAULT_MEMORY_LIMIT_GIB", "MEMORY_LIMIT_VARIABLE", "check_memory",
           "estimated_memory_bytes", "memory_limit_bytes"]

#: Environment variable holding the memory limit in GiB (default
#: :data:`DEFAULT_MEMORY_LIMIT_GIB`); a system whose estimate
#: (:func:`estimated_memory_bytes`) exceeds it is refused at validation.
MEMORY_LIMIT_VARIABLE = "MDWRINKLE_MAX_MEMORY_GIB"

#: The memory limit without :data:`MEMORY_LIMIT_VARIABLE`, in GiB.
DEFAULT_MEMORY_LIMIT_GIB = 4.0

#: Peak resident memory of one run, measured (peak RSS of one relaxation step
#: with OpenMM's CPU platform, and of a linear-stability scan, at N = 1e5 ..
#: 1e6): the Python process with its libraries ...
MEMORY_BASE_BYTES = 250 * 2**20
#: ... plus, per ring site (per unit of N), the OpenMM context, the L-BFGS
#: history and the step's position copies (1150 B measured) ...
MEMORY_RELAX_BYTES_PER_N = 1300
#: ... plus the linear-stability scan (the 4x4 mode Hessians, 400 B measured) ...
MEMORY_STABILITY_BYTES_PER_N = 500
#: ... plus the spectra the run keeps (per recorded row, the power of N/2 + 1
#: modes of each of the two chains, float64, held twice when a checkpoint
#: stacks them) ...
MEMORY_SPECTRA_BYTES_PER_N_ROW = 2 * 8
#: ... and the trajectory frames it keeps (2N x 2 float32, stacked into 2N x 3
#: Angstrom when written).
MEMORY_FRAME_BYTES_PER_N = 2 * (8 + 12)


def memory_limit_bytes() -> float:
    """The memory limit (bytes): ``MDWRINKLE_MAX_MEMORY_GIB`` GiB, default 4 GiB."""
    text = os.environ.get(MEMORY_LIMIT_VARIABLE)
    if text is None or not text.strip():
        return DEFAULT_MEMORY_LIMIT_GIB * 2**30
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not (math.isfinite(value) and value > 0):
        raise ParameterError(
            f"{MEMORY_LIMIT_VARIABLE}: got {text!r}; accepted: a number of GiB > 0"
        )
    return value * 2**30


def _per_n_bytes(system: "mdwrinkle.config.schema.SystemParameters") -> float:
    """Bytes per unit of N of a run of ``system`` (see the MEMORY_* constants)."""
    p = system.protocol
    steps = math.ceil(p.max_strain / p.delta)
    rows = steps // p.report_every + 8  # + event rows
    frames = steps // p.trajectory_every + 8  # + start and event frames
    return (MEMORY_RELAX_BYTES_PER_N + MEMORY_STABILITY_BYTES_PER_N
            + MEMORY_SPECTRA_BYTES_PER_N_ROW * rows + MEMORY_FRAME_BYTES_PER_N * frames)


def estimated_memory_bytes(system: "mdwrinkle.config.schema.SystemParameters") -> float:
    """Peak memory (bytes) that a run of ``system`` is estimated to need.

    Linear in ``model.N``: :data:`MEMORY_BASE_BYTES` plus, per unit of N, the
    OpenMM relaxation, the linear-stability scan, and the spectra rows and
    trajectory frames the run holds (their numbers follow from ``max_strain /
    delta``, ``report_every`` and ``trajectory_every``).  An estimate from
    measured peaks, meant to refuse what cannot fit, not to budget exactly.
    """
    return MEMORY_BASE_BYTES + system.model.N * _per_n_bytes(system)


def check_memory(system: "mdwrinkle.config.schema.SystemParameters") -> None:
    """Refuse a system whose estimated memory exceeds the limit (one line, naming model.N).

    Raises
    ------
    ParameterError
        If :func:`estimated_memory_bytes` exceeds :func:`memory_limit_bytes`.
    """
    limit = memory_limit_bytes()
    need = estimated_memory_bytes(system)
    if need <= limit:
        return
    largest = max(0, int((limit - MEMORY_BASE_BYTES) / _per_n_bytes(system)))
    raise ParameterError(
        f"model.N: got {system.model.N}, which needs about {need / 2**30:.3g} GiB, above the "
        f"limit of {limit / 2**30:.3g} GiB; accepted: N <= {largest} with this protocol, or "
        f"raise the limit with {MEMORY_LIMIT_VARIABLE}=<GiB>"
    )

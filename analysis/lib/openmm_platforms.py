"""Which OpenMM platforms can run here: the one platform probe of the analysis scripts.

A platform may be installed and still unusable (a GPU platform without a device
or a driver); :func:`usable` makes a one-particle context to find out, and
:func:`usable_platforms` says, for the platforms that are not, why.
"""

from __future__ import annotations

#: The platforms on the CPU, always tried.
CPU_PLATFORMS = ("Reference", "CPU")
#: Accelerator platforms, tried when installed.
GPU_PLATFORMS = ("CUDA", "OpenCL", "HIP", "Metal")


def why_unusable(platform: str) -> str | None:
    """None if a context can be made on ``platform``, else why not (one line)."""
    import openmm

    from mdwrinkle.model.openmm_system import available_platforms

    if platform not in available_platforms():
        return "not installed"
    try:
        system = openmm.System()
        system.addParticle(1.0)
        openmm.Context(system, openmm.VerletIntegrator(1e-3), openmm.Platform.getPlatformByName(platform))
    except Exception as error:  # noqa: BLE001  (OpenMMException: no device, no driver)
        return f"no usable device ({str(error).splitlines()[0][:80] if str(error) else type(error).__name__})"
    return None


def usable(platform: str) -> bool:
    """Whether a context can be made on ``platform``."""
    return why_unusable(platform) is None


def usable_platforms(candidates: tuple[str, ...] = CPU_PLATFORMS + GPU_PLATFORMS) -> tuple[list[str], dict[str, str]]:
    """The usable ones of ``candidates`` (in their order), and why each other one is not."""
    found, skipped = [], {}
    for name in candidates:
        reason = why_unusable(name)
        if reason is None:
            found.append(name)
        else:
            skipped[name] = reason
    return found, skipped

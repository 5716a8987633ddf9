"""The registry of protocols: ``protocol.kind`` -> its :class:`~mdwrinkle.protocols.protocol.Protocol`.

The one list of protocols.  What ``protocol.kind`` accepts, the keys of the
``[protocol]`` table and the stepper of a run are all read from it, so adding
a protocol is one package plus one line here (``docs/architecture.md``), or a
call of :func:`register` for a protocol that lives outside the package.  This
module imports no protocol until one is asked for, and nothing heavy itself,
so that the parameters can read it.
"""

from __future__ import annotations

from mdwrinkle.protocols.protocol import Protocol, import_target

__all__ = ["PROTOCOLS", "get_protocol", "make_stepper", "protocol_kinds", "register", "unregister"]

#: ``protocol.kind`` -> ``"module:name"`` of its :class:`Protocol` instance (imported on first use).
PROTOCOLS: dict[str, str | Protocol] = {
    "quasistatic": "mdwrinkle.protocols.quasistatic:PROTOCOL",
    "finite_rate": "mdwrinkle.protocols.finite_rate:PROTOCOL",
    "paper_cg": "mdwrinkle.protocols.paper_cg:PROTOCOL",
}


def protocol_kinds() -> tuple[str, ...]:
    """The accepted values of ``protocol.kind``, in registry order."""
    return tuple(PROTOCOLS)


def get_protocol(kind: str) -> Protocol:
    """The :class:`Protocol` registered as ``kind`` (imported on first use)."""
    entry = PROTOCOLS[kind]
    if isinstance(entry, str):
        entry = import_target(entry)
        if not isinstance(entry, Protocol) or entry.kind != kind:
            raise TypeError(f"{PROTOCOLS[kind]} is not the Protocol of kind {kind!r}")
        PROTOCOLS[kind] = entry
    return entry


def register(protocol: Protocol | str, kind: str | None = None) -> None:
    """Add a protocol (an instance, or ``"module:name"`` of one with ``kind`` given)."""
    name = protocol.kind if isinstance(protocol, Protocol) else kind
    if not name:
        raise ValueError("register(\"module:name\", kind): the kind is needed with a target name")
    if name in PROTOCOLS:
        raise ValueError(f"protocol.kind {name!r} is registered already")
    PROTOCOLS[name] = protocol


def unregister(kind: str) -> None:
    """Remove the protocol registered as ``kind`` (tests that register one of their own)."""
    del PROTOCOLS[kind]


def make_stepper(system: "mdwrinkle.config.schema.SystemParameters", start: "numpy.ndarray") -> "mdwrinkle.protocols.stepper.Stepper":
    """The stepper of ``system.protocol.kind``, started from ``start`` at zero strain."""
    return get_protocol(system.protocol.kind).make_stepper(system, start)

"""Checked fields: the building blocks of every parameter dataclass.

A field of a parameter dataclass carries its check in its metadata
(:func:`check`: the Python type, the accepted range in words and its test;
:func:`param` adds the meaning).  A dataclass deriving from
:class:`CheckedOnBuild` checks and types every field when it is built, from a
system file or directly in Python, so ``ModelParameters(N=3)`` raises as
``model.N = 3`` in a file does.  The tables of ``mdwrinkle.config.schema``,
the options of each protocol (``mdwrinkle.protocols.*.options``) and the
parameters of each extra term (``mdwrinkle.model.terms``) are all built from
these, and this module imports nothing of the package but its errors, so that
each of them can.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import field
from typing import Any, Callable, ClassVar, Mapping

from mdwrinkle.errors import ParameterError

__all__ = ["CONSTANT", "CONSTANT_OR_ZERO", "CheckedOnBuild", "INT32_MAX", "LENGTH", "MAX_MODEL_VALUE",
           "MAX_STEPS", "NON_NEGATIVE", "POSITIVE", "UNIT_OPEN", "check", "coerce", "finite",
           "integer_at_least", "one_of", "param", "sub_table"]


def finite(value: float) -> bool:
    """Whether ``value`` is a finite number."""
    return math.isfinite(value)


def check(kind: type, accepted: str | Callable[[], str], predicate=lambda v: True, choices=None):
    """Field metadata: the Python type, a human-readable range and its test.

    ``accepted`` (and ``choices``) may be callables, read when a value is
    checked: the accepted protocol kinds grow when a protocol is registered.
    """
    return {"kind": kind, "accepted": accepted, "predicate": predicate, "choices": choices}


def one_of(choices) -> dict:
    """The check of a string among ``choices`` (a tuple, or a callable returning one)."""
    def words():
        values = choices() if callable(choices) else choices
        return "one of " + ", ".join(repr(c) for c in values)
    return check(str, words if callable(choices) else words(), choices=choices)


def integer_at_least(low: int) -> dict:
    """The check of an integer ``>= low``."""
    return check(int, f"an integer >= {low}", lambda v: v >= low)


POSITIVE = check(float, "a finite number > 0", lambda v: finite(v) and v > 0)
NON_NEGATIVE = check(float, "a finite number >= 0", lambda v: finite(v) and v >= 0)
UNIT_OPEN = check(float, "a finite number with 0 < value < 1", lambda v: finite(v) and 0 < v < 1)

#: Largest length (R0, a3) and model constant (V1, V2, V3, J) accepted: the
#: energy of Eq. (sim), V (length)^2 N, and the float32 Angstrom of the DCD stay
#: far from overflow (R0 = 1e308 would make every position infinite).
MAX_MODEL_VALUE = 1e8
LENGTH = check(float, f"a finite number > 0 and <= {MAX_MODEL_VALUE:g}",
               lambda v: finite(v) and 0 < v <= MAX_MODEL_VALUE)
CONSTANT = check(float, f"a finite number > 0 and <= {MAX_MODEL_VALUE:g}",
                 lambda v: finite(v) and 0 < v <= MAX_MODEL_VALUE)
CONSTANT_OR_ZERO = check(float, f"a finite number >= 0 and <= {MAX_MODEL_VALUE:g}",
                         lambda v: finite(v) and 0 <= v <= MAX_MODEL_VALUE)

#: Largest C ``int`` (OpenMM's random seed and iteration counts are 32-bit).
INT32_MAX = 2**31 - 1

#: Most steps a run may take (a signed 64-bit count: the ``step`` columns).
MAX_STEPS = 2**63 - 1


def param(default, checked: dict, doc: str):
    """A dataclass field with its check (:func:`check`) and its meaning ``doc``."""
    return field(default=default, metadata={**checked, "doc": doc})


def accepted_words(meta: Mapping[str, Any]) -> str:
    """The accepted range of a field, in words."""
    accepted = meta["accepted"]
    return accepted() if callable(accepted) else accepted


class CheckedOnBuild:
    """Validation at the source: every field is checked against its metadata
    (:func:`coerce`) when the dataclass is built, from a system file or
    directly in Python, and stored typed (an int given for a float becomes a float)."""

    #: The table of a system file this dataclass is (the ``section`` of ``section.key``).
    section: ClassVar[str]

    def __post_init__(self):
        for spec in dataclasses.fields(self):
            object.__setattr__(self, spec.name, coerce(self.section, spec, getattr(self, spec.name)))


def sub_table(cls: type, optional: bool):
    """Builder of a sub-table's dataclass ``cls`` from a mapping (or an instance; ``None``
    for an optional term that is off), validating every key, for :func:`coerce`."""

    def build(name: str, value: Any):
        if isinstance(value, cls) or (optional and value is None):
            return value
        if not isinstance(value, Mapping):
            raise ParameterError(f"{name}: expected a table, got {type(value).__name__} {value!r}")
        fields = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(value) - fields)
        if unknown:
            raise ParameterError(f"{name}.{unknown[0]}: unknown key; accepted keys: "
                                 f"{', '.join(sorted(fields))}")
        return cls(**value)

    return build


def coerce(section: str, spec: dataclasses.Field, value: Any) -> Any:
    """Check one value against its field's metadata and return it typed."""
    meta = spec.metadata
    name = f"{section}.{spec.name}"
    if "table" in meta:  # a sub-table (model.extra and its terms): its own dataclass
        return meta["table"](name, value)
    kind = meta["kind"]
    # NumPy numbers (from a sweep grid, a script) as plain ones (NumPy's bool is
    # neither Integral nor Real; this module imports no NumPy: see tests/test_packaging.py)
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        value = int(value)
    elif isinstance(value, numbers.Real) and not isinstance(value, bool):
        value = float(value)
    if kind is float:
        ok_type = isinstance(value, (int, float)) and not isinstance(value, bool)
        value = float(value) if ok_type else value
    elif kind is int:
        ok_type = isinstance(value, int) and not isinstance(value, bool)
    else:
        ok_type = isinstance(value, kind)
    if not ok_type:
        raise ParameterError(
            f"{name}: expected {kind.__name__}, got {type(value).__name__} {value!r}; "
            f"accepted: {accepted_words(meta)}"
        )
    choices = meta["choices"]
    choices = choices() if callable(choices) else choices
    if choices is not None and value not in choices:
        raise ParameterError(f"{name}: got {value!r}; accepted: {accepted_words(meta)}")
    if not meta["predicate"](value):
        raise ParameterError(f"{name}: got {value!r}; accepted: {accepted_words(meta)}")
    return value

"""The registry of ``[model.extra]`` terms: ``name`` -> ``"module:Class"`` of its :class:`Term`.

The one list of terms.  The sub-tables ``[model.extra]`` accepts (and the
error that names them), the OpenMM forces of the system, the NumPy reference,
the Hessian of the Newton and implicit steps, the linear stability of the
circle and paper_cg's line energy all read it, so adding a term is one module
(a subclass of :class:`mdwrinkle.model.terms.term.Term`) plus one line in
:data:`TERMS` and its parameters dataclass in :data:`PARAMETERS`, or a call
of :func:`register` for a term that lives outside the package (a test, a
script).

This module imports no NumPy: a term's class (its arithmetic) is imported on
first use (:func:`term_class`), its parameters dataclass (light, in
:mod:`mdwrinkle.model.terms.parameters` or the caller's module) is held
here, so that :mod:`mdwrinkle.config.schema` can read the registry.
"""

from __future__ import annotations

import importlib

from mdwrinkle.model.terms.parameters import ExcludedVolumeParameters, QuarticRungParameters

__all__ = ["PARAMETERS", "TERMS", "parameters_of", "register", "term_class", "term_names",
           "shared_terms_of", "terms_of", "unregister"]

#: Sub-table name -> ``"module:Class"`` of its term (imported on first use), or the class.
TERMS: dict[str, "str | type"] = {
    "excluded_volume": "mdwrinkle.model.terms.excluded_volume:ExcludedVolume",
    "quartic_rungs": "mdwrinkle.model.terms.quartic_rungs:QuarticRungs",
}

#: Sub-table name -> the parameters dataclass of ``[model.extra.NAME]``.
PARAMETERS: dict[str, type] = {
    "excluded_volume": ExcludedVolumeParameters,
    "quartic_rungs": QuarticRungParameters,
}


def term_names() -> tuple[str, ...]:
    """The sub-tables ``[model.extra]`` accepts, in registry order."""
    return tuple(TERMS)


def parameters_of(name: str) -> type:
    """The parameters dataclass of the term ``name`` (no import of its arithmetic)."""
    return PARAMETERS[name]


def term_class(name: str) -> type:
    """The :class:`~mdwrinkle.model.terms.term.Term` subclass registered as ``name``."""
    entry = TERMS[name]
    if isinstance(entry, str):
        module, _, attribute = entry.partition(":")
        entry = getattr(importlib.import_module(module), attribute)
        if getattr(entry, "name", None) != name:
            raise TypeError(f"{TERMS[name]} is not the term {name!r} (its name is "
                            f"{getattr(entry, 'name', None)!r})")
        TERMS[name] = entry
    return entry


def register(term: "type | str", parameters: type | None = None, name: str | None = None) -> None:
    """Add a term: a :class:`Term` subclass (its ``name`` and ``parameters_class`` are read),
    or ``"module:Class"`` with ``name`` and ``parameters`` given.

    Raises
    ------
    ValueError
        If the name is registered already or the name or parameters are missing.
    """
    if not isinstance(term, str):
        name = name or term.name
        parameters = parameters or term.parameters_class
    if not name or parameters is None:
        raise ValueError('register("module:Class", parameters, name): the name and the '
                         "parameters dataclass are needed with a target name")
    if name in TERMS:
        raise ValueError(f"model.extra.{name} is registered already")
    TERMS[name] = term
    PARAMETERS[name] = parameters


def unregister(name: str) -> None:
    """Remove the term registered as ``name`` (tests that register one of their own)."""
    del TERMS[name]
    del PARAMETERS[name]


def terms_of(model) -> list:
    """The terms ``model.extra`` switches on, built for ``model``, in registry order."""
    return [term_class(name)(model, values) for name, values in model.extra.items()]


#: :func:`shared_terms_of`'s built terms, by model and term classes (a few models per process).
_SHARED: dict = {}
_SHARED_MAX = 8


def shared_terms_of(model) -> tuple:
    """:func:`terms_of`, built once per model and kept: the hot paths (the NumPy reference's
    energy, paper_cg's line energies) would otherwise rebuild each term's particle tuples at
    every call, and a term may keep a cache of its own there (the excluded volume's
    neighbour list, which checks its own validity at each use)."""
    if not model.extra.names:
        return ()
    key = (model, tuple(term_class(name) for name in model.extra.names))
    terms = _SHARED.get(key)
    if terms is None:
        if len(_SHARED) >= _SHARED_MAX:
            _SHARED.pop(next(iter(_SHARED)))
        terms = _SHARED[key] = tuple(terms_of(model))
    return terms

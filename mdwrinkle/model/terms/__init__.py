"""The terms of ``[model.extra]``: one module per term, a documented base, a registry.

* :mod:`.term`: the base class :class:`~mdwrinkle.model.terms.term.Term`, the
  contract every term fulfils (its OpenMM force, NumPy energy and gradient,
  Hessian blocks, energy along a line, and what it adds to the linear
  stability of the circle);
* :mod:`.parameters`: the parameters dataclasses of the packaged terms (light:
  no NumPy, so that :mod:`mdwrinkle.config.schema` can read them);
* :mod:`.registry`: ``name -> "module:Class"``, with :func:`~.registry.register`
  for a term defined elsewhere (a test, a script);
* :mod:`.excluded_volume`, :mod:`.quartic_rungs`: the packaged terms.

This package's ``__init__`` imports nothing, so that reading the registry or
the parameters loads no NumPy.
"""

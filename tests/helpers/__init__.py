"""What the tests share: tolerances, parity measures, systems, runs and a toy protocol.

Imported as ``helpers.<module>`` (``pythonpath = ["tests"]`` in pyproject.toml's
``[tool.pytest.ini_options]``): no test edits ``sys.path``.
"""

"""The old import path of :mod:`helpers.tolerances`, for tests/test_analysis_platforms.py.

That module (owned elsewhere) still reads ``from tolerances import ...``; once it
imports ``helpers.tolerances`` this file goes.  Every other test imports
``helpers.tolerances``.
"""

from helpers.tolerances import *  # noqa: F401,F403

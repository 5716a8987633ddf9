"""Old import path of :mod:`mdwrinkle.theory.stability`, kept for one release (docs/api.md).

``import mdwrinkle.stability`` gives the module :mod:`mdwrinkle.theory.stability` itself.
"""

import sys

from mdwrinkle.theory import stability as _module

sys.modules[__name__] = _module

"""Old import path of :mod:`mdwrinkle.config.schema`, kept for one release (docs/api.md).

``import mdwrinkle.parameters`` gives the module :mod:`mdwrinkle.config.schema` itself.
"""

import sys

from mdwrinkle.config import schema as _module

sys.modules[__name__] = _module

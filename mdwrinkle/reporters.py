"""Old import path of :mod:`mdwrinkle.runner.reporters`, kept for one release (docs/api.md).

``import mdwrinkle.reporters`` gives the module :mod:`mdwrinkle.runner.reporters` itself.
"""

import sys

from mdwrinkle.runner import reporters as _module

sys.modules[__name__] = _module

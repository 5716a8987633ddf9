"""Old import path of :mod:`mdwrinkle.runner.shrink_run`, kept for one release (docs/api.md).

``import mdwrinkle.run`` gives the module :mod:`mdwrinkle.runner.shrink_run` itself.
"""

import sys

from mdwrinkle.runner import shrink_run as _module

sys.modules[__name__] = _module

"""``python -m mdwrinkle.cli ...``: the same as the ``mdwrinkle`` command."""

import sys

from mdwrinkle.cli import main

sys.exit(main())

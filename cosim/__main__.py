"""``python -m cosim``: the same command line as the ``cosim`` script."""

import sys

from cosim.cli import main

sys.exit(main())

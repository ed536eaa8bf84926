"""``python -m cosim``: the same command line as the ``cosim`` script."""

import sys

from cosim.cli.parser import main

sys.exit(main())

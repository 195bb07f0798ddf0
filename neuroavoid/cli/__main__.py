"""``python -m neuroavoid.cli``: the command line (as ``python -m neuroavoid``)."""

import sys

from neuroavoid.cli import main

sys.exit(main())

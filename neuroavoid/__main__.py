"""``python -m neuroavoid``: the command line (:mod:`neuroavoid.cli`)."""

import sys

from neuroavoid.cli import main

sys.exit(main())

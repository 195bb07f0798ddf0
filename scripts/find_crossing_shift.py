"""Search shifts of a scenario's obstacle path for one that crosses a link mid-task.

    python scripts/find_crossing_shift.py [SCENARIO] [--link NAME_OR_INDEX] [--window T0 T1]

The same as ``neuroavoid place`` (``neuroavoid/sim/placement.py``): any path kind, any link; says
why when it finds nothing.
"""

from __future__ import annotations

import sys

from neuroavoid.cli import main

if __name__ == "__main__":
    args = sys.argv[1:]
    if not args or args[0].startswith("-"):
        args = ["pa10-paper", *args]
    if "--link" not in args:
        args += ["--link", "1"]
    sys.exit(main(["place", *args]))

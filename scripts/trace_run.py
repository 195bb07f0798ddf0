"""Follow one scenario through ``run()``: on every call path (the stack of package functions
active at a call), how many times each package module is entered, that is how many separate
stretches of the path it holds.  A path ``runner -> build -> chain -> capsules -> chain`` enters
``chain`` twice: the call went back up to a module already on the path.  Calls into numpy,
MuJoCo and the standard library are not on the path.

    python scripts/trace_run.py [SCENARIO ...]

Prints, per scenario, the most entries of one module on one path and that path (the layering
keeps it at 1; the acceptance limit is 2), and the modules the run entered at all.
"""

from __future__ import annotations

import sys
from collections import Counter

import neuroavoid


def trace(scenario_name: str) -> tuple[int, list[str], set[str]]:
    """The most entries of one module on one call path, that path, and every module seen."""
    scenario = neuroavoid.load_scenario(scenario_name)
    stack: list[str] = []
    worst: tuple[int, list[str]] = (0, [])
    seen: set[str] = set()
    seen_paths: set[tuple[str, ...]] = set()

    def profile(frame, event, arg):
        nonlocal worst
        if event not in ("call", "return"):
            return
        module = frame.f_globals.get("__name__", "")
        if not module.startswith("neuroavoid"):
            return
        if event == "return":
            if stack:
                stack.pop()
            return
        stack.append(module)
        seen.add(module)
        path = tuple(m for i, m in enumerate(stack) if i == 0 or stack[i - 1] != m)
        if path in seen_paths:
            return
        seen_paths.add(path)
        most = max(Counter(path).values())
        if most > worst[0]:
            worst = (most, list(path))

    sys.setprofile(profile)
    try:
        neuroavoid.run(scenario)
    finally:
        sys.setprofile(None)
    return worst[0], worst[1], seen


def main() -> int:
    names = sys.argv[1:] or ["pa10-crossing", "panda-crossing"]
    code = 0
    for name in names:
        most, path, seen = trace(name)
        short = " -> ".join(m.removeprefix("neuroavoid.") for m in path)
        print(f"{name}: at most {most} entries of one module on one call path ({short})")
        print(f"  modules entered: {len(seen)}")
        code |= most > 2
    return code


if __name__ == "__main__":
    sys.exit(main())

"""Randomised safety suite: with avoidance, no case touches the arm without being flagged.

Runs ``--neuroavoid-cases N`` seeded cases (default 2; ``scripts/safety_suite.py`` for counts).
"""

from __future__ import annotations

from neuroavoid.safety import random_case, run_case


def test_random_cases_never_fail_silently(neuroavoid_cases):
    """Every case has zero contacts, or the controller flagged (8) infeasible with a reason, or
    the contact is with the immovable base and is reported as such."""
    outcomes = [run_case(seed) for seed in range(neuroavoid_cases)]
    silent = [c for c in outcomes if c.outcome == "fail"]
    assert not silent, silent
    for case in outcomes:
        if case.outcome == "infeasible":
            assert "infeasible from t =" in case.reason


def test_random_cases_are_seeded_and_aimed_at_the_arm():
    """The same seed gives the same case; the obstacle starts away from the arm and moves."""
    a, b = random_case(3), random_case(3)
    assert a == b
    assert random_case(4) != a
    ob = a.obstacles[0]
    assert ob.path == "line" and 0.03 <= sum(v * v for v in ob.velocity) ** 0.5 <= 0.1

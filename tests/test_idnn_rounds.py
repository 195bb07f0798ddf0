"""The IDNN's rounds past its period (``idnn_max_steps``): where the network's command is
farther than ``idnn_tol`` from the exact solution of (8) after the period's Euler steps, it goes
on at the same step, in rounds of the period's count, until within ``idnn_tol`` or the budget
is spent.  Checked on held problems (the compiled kernel, the numpy reference and quadprog) and
on the cluttered scene it was built for."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import quadprog

from neuroavoid.control import kernels
from neuroavoid.control.config import ControllerConfig
from neuroavoid.control.core import CONSTANTS
from neuroavoid.control.limits import MAX_IDNN_EXTRA
from neuroavoid.errors import ParameterError
from neuroavoid.reference.velocity import JointVelocitySolver
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario

N = 7
TOL, DT, EPS = 1e-3, 1e-3, 1e-4


#: Seeds of _problem whose cold-started network lags after one period (asserted below).
SEEDS = (0, 1, 2, 3, 4, 7, 8, 10, 12, 13, 14, 16)


def _problem(seed: int, apart: float = 0.4):
    """A 7-joint problem whose first row nearly repeats the task's first rows (``apart``: how
    far from them; a slow mode of the network, as in clutter), active at the solution; a
    second row inactive."""
    rng = np.random.default_rng(seed)
    J = rng.normal(size=(3, N)) * 0.5
    L = np.vstack([J[0] + 0.3 * J[1] + apart * rng.normal(size=N), 0.3 * rng.normal(size=N)])
    rdot = 0.05 * rng.normal(size=3)
    b = L @ (np.linalg.pinv(J) @ rdot) - np.array([0.01, -0.5])
    return L, b, J, rdot, -np.full(N, 2.0), np.full(N, 2.0)


def _quadprog(L, b, J, rdot, lo, hi) -> np.ndarray:
    """(8) by quadprog (C^T x >= b form): min |v|^2 / 2, J v = rdot, L v <= b, lo <= v <= hi."""
    C = np.vstack([J, -L, np.eye(N), -np.eye(N)]).T
    return quadprog.solve_qp(np.eye(N), np.zeros(N), C, np.concatenate([rdot, -b, lo, -hi]),
                             meq=3)[0]  # fmt: skip


def _tick(problem, max_steps: int):
    rho, sigma = np.zeros(2), np.zeros(3)
    return kernels.qp_tick(*problem, rho, sigma, DT, EPS, TOL, max_steps)


def _reference(problem, max_steps: int):
    L, b, J, rdot, lo, hi = problem
    solver = JointVelocitySolver(eps=EPS, tol=TOL, predict=False, max_steps=max_steps)
    return solver.step(J, rdot, L, b, lo, hi, DT)


@pytest.mark.parametrize("apart", [0.4, 0.02])
@pytest.mark.parametrize("seed", SEEDS)
def test_the_network_goes_on_until_within_the_tolerance(seed, apart):
    """Cold-started on a slow problem: one period lags; with the budget the network's own
    command is sent where it comes within idnn_tol of quadprog's solution, after a whole
    number of the period's rounds; the numpy reference takes the same steps to the same
    command; a problem too slow for the budget (``apart`` 0.02) lags at the budget and sends
    v*.  Red with the rounds removed (no extra step), with a round's error left stale (the
    loop runs to the budget), or with the reference's rounds counted differently."""
    problem = _problem(seed, apart)
    exact = _quadprog(*problem)
    period = _tick(problem, 0)
    assert period.status.value == "lagging" and period.steps > 0  # the case it is for
    assert np.abs(period.v - exact).max() <= 1e-7  # a lagging tick sends v*
    more = _tick(problem, 2000)
    assert more.steps % period.steps == 0 or more.steps == 2000
    ref = _reference(problem, 2000)
    assert ref.steps == more.steps and ref.status == more.status.value
    np.testing.assert_allclose(ref.v, more.v, atol=1e-9)
    if more.status.value == "ok":
        assert period.steps < more.steps <= 2000
        assert np.abs(more.v - exact).max() <= TOL
        # not one round more than it needed
        assert _tick(problem, more.steps - period.steps).status.value == "lagging"
    else:  # at the budget, or stopped where it could not get there (the test below)
        assert more.steps <= 2000 and np.abs(more.v - exact).max() <= 1e-7


def test_the_budget_turns_the_slow_problems_into_the_networks_own():
    """Every problem of SEEDS lags after one period and is the network's own with the budget;
    at least half of the far slower ones still lag at the budget."""
    assert [_tick(_problem(seed), 2000).status.value for seed in SEEDS] == ["ok"] * len(SEEDS)
    slow = [_tick(_problem(seed, 0.02), 2000).status.value for seed in SEEDS]
    assert slow.count("lagging") >= len(SEEDS) // 2, slow  # the budget's other side


def test_rounds_that_cannot_succeed_stop_and_change_nothing(monkeypatch):
    """The rounds stop before the budget where the error no longer shrinks fast enough to
    reach idnn_tol in it.  Against the numpy reference with that rule switched off (the whole
    budget): every problem the budget makes the network's own is still the network's own,
    with the same command; every one that lags at the budget lags, sending the same command
    (v*) and leaving the same state (the exact multipliers); and most of the slow ones stop
    well before the budget (the saving).  Red with the rule off in the core (no early stop),
    or with it stopping wherever the tolerance is not met after its first rounds."""
    from neuroavoid.reference import velocity

    assert (velocity.RATE_MIN, velocity.RATE_ROUNDS, velocity.RATE_MARGIN) == (
        CONSTANTS["IDNN_RATE_MIN"],
        CONSTANTS["IDNN_RATE_ROUNDS"],
        CONSTANTS["IDNN_RATE_MARGIN"],
    )
    monkeypatch.setattr(velocity, "RATE_MIN", 10**9)  # the reference: the whole budget
    lagging, early, saved = 0, 0, 0
    # (69, 0.2): its period is 90 steps, and it comes within tol in the budget's last 20
    cases = [(apart, seed) for apart in (0.4, 0.1, 0.05, 0.02) for seed in SEEDS]
    for apart, seed in [*cases, (0.2, 69)]:
        problem = _problem(seed, apart)
        L, b, J, rdot, lo, hi = problem
        rho, sigma = np.zeros(2), np.zeros(3)
        tick = kernels.qp_tick(*problem, rho, sigma, DT, EPS, TOL, 2000)
        solver = JointVelocitySolver(eps=EPS, tol=TOL, predict=False, max_steps=2000)
        full = solver.step(J, rdot, L, b, lo, hi, DT)
        assert tick.status.value == full.status, (apart, seed)
        np.testing.assert_allclose(tick.v, full.v, atol=1e-9)
        if full.status == "lagging":
            assert full.steps == 2000
            np.testing.assert_allclose(rho, solver.net.rho[0], atol=1e-9)
            np.testing.assert_allclose(sigma, solver.net.sigma[0], atol=1e-9)
            lagging += 1
            early += tick.steps < 2000
            saved += 2000 - tick.steps
        else:
            assert tick.steps == full.steps
    # the saving: most of those that lag at the budget stop before it, a fifth of its steps
    assert lagging >= 24 and early >= 2 * lagging // 3 and saved >= 0.2 * 2000 * lagging


def test_the_rounds_stop_where_the_reference_stops():
    """80 held problems of every speed: the compiled rounds stop after the same steps with the
    same status as the numpy reference's (rule on in both).  Red with the core's rule looking
    one round back instead of four, or with its margin 1 instead of 3."""
    for apart in (0.4, 0.2, 0.1, 0.05, 0.02):
        for seed in range(16):
            problem = _problem(seed, apart)
            L, b, J, rdot, lo, hi = problem
            tick = kernels.qp_tick(*problem, np.zeros(2), np.zeros(3), DT, EPS, TOL, 2000)
            solver = JointVelocitySolver(eps=EPS, tol=TOL, predict=False, max_steps=2000)
            ref = solver.step(J, rdot, L, b, lo, hi, DT)
            assert (tick.steps, tick.status.value) == (ref.steps, ref.status), (apart, seed)


def test_huge_entries_are_refused_and_a_nan_command_is_never_ok():
    """Rows so large that the step's sum of squares overflows are refused by name (the step
    count would be cast from infinity); a finite state so large that the network's command is
    NaN lags and sends the exact one, finite (a NaN distance to v* once passed the check).
    Red with the distance's NaN dropped (fmax)."""
    L, b, J, rdot, lo, hi = _problem(2, 0.4)
    with pytest.raises(ParameterError, match="too large"):
        kernels.qp_tick(L * 1e200, b, J, rdot, lo, hi, np.zeros(2), np.zeros(3), DT, EPS, TOL)
    with pytest.raises(ParameterError, match="too large"):
        kernels.qp_tick(L, b, J * 1e160, rdot, lo, hi, np.zeros(2), np.zeros(3), DT, EPS, TOL)
    exact = _quadprog(L, b, J, rdot, lo, hi)
    rho, sigma = np.array([1.7e308, 0.0]), np.array([1.7e308, 1.7e308, 0.0])
    tick = kernels.qp_tick(L, b, J, rdot, lo, hi, rho, sigma, DT, EPS, TOL, 2000)
    assert tick.status.value == "lagging" and np.isfinite(tick.v).all()
    assert np.abs(tick.v - exact).max() <= 1e-7


def test_the_budget_is_checked():
    assert ControllerConfig().idnn_max_steps == 2000
    assert ControllerConfig(idnn_max_steps=0).idnn_max_steps == 0
    assert ControllerConfig(idnn_max_steps=500.0).idnn_max_steps == 500
    assert MAX_IDNN_EXTRA == CONSTANTS["MAX_IDNN_EXTRA"]
    assert ControllerConfig(idnn_max_steps=np.int64(7)).idnn_max_steps == 7
    for bad in (-1, 1.5, True, "2000", float("nan"), float("inf"), MAX_IDNN_EXTRA + 1, 10**400):
        with pytest.raises(ParameterError, match="idnn_max_steps must be a whole number"):
            ControllerConfig(idnn_max_steps=bad)
    with pytest.raises(ParameterError, match="qp_tick: max_steps must be a whole number"):
        _tick(_problem(0), -5)


def test_rounds_from_a_carried_state_match_the_reference():
    """Ten ticks of one slow problem whose task velocity turns a little each tick, the state
    carried from tick to tick (no prediction): the compiled kernel and the numpy reference
    take the same steps to the same commands on every tick, rounds or not."""
    L, b, J, rdot, lo, hi = _problem(3)
    rho, sigma = np.zeros(2), np.zeros(3)
    solver = JointVelocitySolver(eps=EPS, tol=TOL, predict=False, max_steps=2000)
    rounds = 0
    for k in range(10):
        rd = rdot + 0.004 * k * np.array([1.0, -0.5, 0.2])
        tick = kernels.qp_tick(L, b, J, rd, lo, hi, rho, sigma, DT, EPS, TOL, 2000)
        ref = solver.step(J, rd, L, b, lo, hi, DT)
        assert (ref.steps, ref.status) == (tick.steps, tick.status.value), k
        np.testing.assert_allclose(ref.v, tick.v, atol=1e-9)
        np.testing.assert_allclose(solver.net.rho[0], rho, atol=1e-9)
        rounds += tick.steps > _tick((L, b, J, rd, lo, hi), 0).steps
    assert rounds >= 1  # some tick went past its period from a carried state


@pytest.mark.slow
def test_the_cluttered_scene_lags_on_at_most_five_percent_of_ticks():
    """panda-clutter (10 s, the defaults): the network's own command on all but <= 5 % of the
    ticks (10.7 % with the period alone, docs/reproduction.md), every such command within
    idnn_tol of the exact solution, no contact.  Red with idnn_max_steps = 0."""
    sc = load_scenario("panda-clutter")
    res = run(sc)
    status, error = res.log["status"], res.log["idnn_error"]
    assert np.mean(status == 1) <= 0.05, np.mean(status == 1)
    assert np.max(error[status == 0]) <= sc.controller.idnn_tol
    assert res.metrics["contact_steps"] == 0
    period_alone = dataclasses.replace(sc.controller, idnn_max_steps=0)
    alone = run(dataclasses.replace(sc, controller=period_alone))
    assert np.mean(alone.log["status"] == 1) > 2 * np.mean(status == 1)

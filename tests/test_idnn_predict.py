"""The IDNN's predicted start (``idnn_predict``): each tick's network starts from ``2 x_k -
x_{k-1}`` of its carried state where the two ticks before were solved.  The compiled tick and
the numpy reference agree on it (tests/test_compiled.py, red when either prediction is
changed); here: what it buys in the cluttered scene, and that ``reset`` forgets it."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest

from neuroavoid.sim.build import build_simulation
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def _lagging(predict: bool, seconds: float = 10.0) -> dict:
    sc = load_scenario("panda-clutter")
    # the period's steps alone (idnn_max_steps = 0): what the start buys, not the rounds
    # past the period (tests/test_idnn_rounds.py)
    cfg = dataclasses.replace(sc.controller, idnn_predict=predict, idnn_max_steps=0)
    res = run(dataclasses.replace(sc, controller=cfg, duration=seconds))
    status, error = res.log["status"], res.log["idnn_error"]
    solved = np.isfinite(error)
    return {
        "lagging": int(np.sum(status == 1)),
        "solved": int(solved.sum()),
        "p99": float(np.percentile(error[solved], 99)),
        "contacts": res.metrics["contact_steps"],
        "tol": cfg.idnn_tol,
    }


@pytest.mark.slow
def test_the_prediction_halves_the_lagging_ticks_in_clutter():
    """panda-clutter (10 s): with the prediction the network's command is within idnn_tol of
    the exact solution of (8) on more ticks, and its 99th percentile error is far smaller.
    The bounds come from a replay of the scene's logged problems outside the package (numpy
    Euler steps and daqp, which reproduced the compiled loop's 2,194 lagging ticks): 22.5 %
    -> 10.3 % of the solved ticks, p99 2.1e-2 -> 1.9e-3 rad/s."""
    paper, predicted = _lagging(False), _lagging(True)
    assert paper["lagging"] > 500, paper  # the scene exercises the network's lag
    assert predicted["lagging"] <= 0.6 * paper["lagging"], (paper, predicted)
    assert predicted["p99"] <= 0.25 * paper["p99"], (paper, predicted)
    assert predicted["contacts"] == paper["contacts"] == 0
    # the two runs' paths differ within idnn_tol, so the stretches where (8) has no solution
    # (docs/reproduction.md: LP-confirmed) may begin or end a tick apart: measured equal with
    # the hull network's first step, 2 ticks apart with its longer step
    assert abs(predicted["solved"] - paper["solved"]) <= 5, (paper, predicted)


def test_reset_forgets_the_predicted_state():
    """Ten ticks, reset, the same ten ticks: the same commands (a predictor that kept its
    history or its count of solved ticks would start the second run ahead)."""
    sim = build_simulation(load_scenario("pa10-crossing"))
    model, ctrl = sim.model, sim.controller
    site = model.site(sim.arm.ee_site).id

    def ten_ticks() -> np.ndarray:
        data = mujoco.MjData(model)
        data.qpos[:] = sim.data.qpos  # the scenario's start (not the straight-up arm)
        mujoco.mj_forward(model, data)
        start, speed = data.site_xpos[site].copy(), np.array([0.0, 0.01, 0.004])  # [m/s]
        out = []
        for k in range(10):
            step = ctrl.step(data, start + speed * k * 1e-3, speed)
            # the network's own command on every tick (the cold start's network goes on
            # past its period until within idnn_tol: idnn_max_steps)
            assert step.status == "ok"
            out.append(step.qdot.copy())
            ctrl.apply(data, step)
            mujoco.mj_step(model, data)
        return np.array(out)

    first = ten_ticks()
    ctrl.reset()
    np.testing.assert_array_equal(ten_ticks(), first)

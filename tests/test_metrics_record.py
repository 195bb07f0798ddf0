"""The metrics are declared once (``neuroavoid.sim.metrics.Metrics``): a run's metrics hold
exactly its fields, in its order, then ``null_reasons`` and ``loop``."""

from __future__ import annotations

import dataclasses

from neuroavoid.sim.metrics import Metrics
from neuroavoid.sim.runner import run
from neuroavoid.sim.scenario import load_scenario


def test_run_metrics_are_the_declared_record():
    scenario = dataclasses.replace(load_scenario("pa10-crossing"), duration=0.05)
    metrics = run(scenario).metrics
    declared = [f.name for f in dataclasses.fields(Metrics)]
    assert list(metrics) == [*declared, "null_reasons", "loop"]

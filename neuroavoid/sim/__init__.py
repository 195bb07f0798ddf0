"""Stage 4: a scenario's simulation (the scenario file and its schema, the scene and its checks,
the loop driver, the ground truth, the metrics).  Uses the stages below it."""

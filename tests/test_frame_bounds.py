"""An ObstacleFrame whose geom or body id is not in the model is refused with a package error
before the compiled tick reads the pose (an id of 10**7 used to end the process with SIGSEGV;
-5 or nbody read other memory).  Each case runs in its own process: a signal fails the test
instead of ending the suite."""

from __future__ import annotations

import subprocess
import sys

import pytest

CASE = """
import sys
import mujoco
import neuroavoid
from neuroavoid.arm.pa10 import SCENE_XML
from neuroavoid.geometry.frames import ObstacleFrame
from neuroavoid.geometry.polytope import Polytope

model = mujoco.MjModel.from_xml_path(str(SCENE_XML))
data = mujoco.MjData(model)
kind, which, shape, size = sys.argv[1], sys.argv[2], sys.argv[3], eval(sys.argv[4])
count = model.ngeom if kind == "geom" else model.nbody
ident = {"huge": 10**7, "negative": -5, "count": count, "bool": True}[which]
box = Polytope.box([0.05, 0.05, 0.05])
try:
    frame = ObstacleFrame("bad", kind, ident, box, 0.0, shape, size)
    ctrl = neuroavoid.Controller(model, ee="ee", obstacles=[frame])
    out = ctrl.step(data, [0.5, 0.0, 0.5])
except neuroavoid.NeuroavoidError as exc:
    print("refused:", exc)
    sys.exit(0)
print("accepted", out.distance)
sys.exit(1)
"""


@pytest.mark.parametrize(
    ("kind", "which", "shape", "size"),
    [
        ("geom", "huge", "polytope", "(0.0, 0.0)"),
        ("body", "huge", "polytope", "(0.0, 0.0)"),
        ("geom", "negative", "polytope", "(0.0, 0.0)"),
        ("body", "count", "polytope", "(0.0, 0.0)"),
        ("geom", "count", "polytope", "(0.0, 0.0)"),
        ("geom", "bool", "polytope", "(0.0, 0.0)"),
        ("geom", "huge", "sphere", "(0.05, 0.0)"),
        ("geom", "negative", "sphere", "(float('nan'), 0.0)"),
    ],
)
def test_out_of_range_frames_are_refused_not_crashed(kind, which, shape, size):
    proc = subprocess.run(
        [sys.executable, "-c", CASE, kind, which, shape, size],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, (proc.returncode, proc.stdout, proc.stderr[-2000:])
    assert "refused:" in proc.stdout and "obstacle frame 'bad'" in proc.stdout, proc.stdout


def test_nan_or_negative_sizes_are_refused():
    from neuroavoid.errors import ParameterError
    from neuroavoid.geometry.frames import ObstacleFrame
    from neuroavoid.geometry.polytope import Polytope

    box = Polytope.box([0.05, 0.05, 0.05])
    for size in [(float("nan"), 0.0), (-0.1, 0.0), (0.05, -1.0), (0.0, 0.1)]:
        with pytest.raises(ParameterError, match="size|radius"):
            ObstacleFrame("s", "geom", 0, box, 0.0, "sphere", size)

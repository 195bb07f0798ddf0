"""API fuzz: seeded random calls of neuroavoid's public API with arguments drawn from pools
that mix valid values with bad ones (None, wrong types, huge and negative ints, NaN and
infinities, complex numbers, unknown names and the arm's own names, bytes, lists of the wrong
length, nested lists, numpy arrays of the wrong shape or dtype, dicts, plain objects).

Usage: ``python tests/api_fuzz_driver.py SEED COUNT`` makes COUNT cases and prints one JSON line
``{"result": k, "package_error": k, "other": [{"call": ..., "exception": ...}], ...}``.  A case
is one API call, or a short chain that builds something valid and then misuses it (a
controller, then steps with bad arguments or bad ``data.time``), so that many calls reach deep.
Its outcome is ``result`` (every call returned), ``package_error`` (a ``NeuroavoidError``
stopped it) or ``other`` (any other exception: a bug).  A signal kills the process (its return
code says which) and a case running past ``CASE_LIMIT_S`` is a hang: faulthandler prints the
stack and exits with code 1.  ``NEUROAVOID_FUZZ_TRACE=1`` prints each call to stderr first
(for finding the call that crashed).

Written from the outside: only the public names, the signatures and the docstrings.
"""

from __future__ import annotations

import copy
import dataclasses
import faulthandler
import json
import math
import os
import random
import select
import signal
import sys
import tempfile
import time
import traceback
import warnings
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

import neuroavoid
from neuroavoid.control.controller import ObstacleFrame
from neuroavoid.geometry.polytope import Polytope

ROOT = Path(__file__).resolve().parents[1]
PA10_SCENE = ROOT / "models" / "pa10" / "scene.xml"
CASE_LIMIT_S = 30  # a case takes well under 1 s; longer is a hang
TRACE = os.environ.get("NEUROAVOID_FUZZ_TRACE") == "1"
NAN, INF = math.nan, math.inf

# -- bad values ---------------------------------------------------------------------------


class Opaque:
    """A plain object of no type the API knows."""

    def __repr__(self) -> str:
        return "Opaque()"


BAD: list[Any] = [
    None, 0, 1, -5, 10**7, -(10**7), 2**63, -(2**63), 2**100, True, False,
    0.0, -0.0, 0.5, -1.0, 1e-300, 1e308, -1e308, NAN, INF, -INF, 1 + 2j, complex(NAN, 0),
    "", "x", "nonexistent", "link4", "forearm", "upper_arm", "hand", "ee", "j1", "world",
    "tetrahedron", "#3", "#10000000", "#-5", "ü" * 3, "x" * 300,
    b"ee", b"", bytearray(b"j1"),
    [], [1.0], [1.0, 2.0], [0.0, 0.0, 0.0, 0.0], [[1.0, 2.0, 3.0]], [[[]]], [[1, 2], [3]],
    [NAN, 0.0, 0.0], [INF, INF, INF], [1e308, 1e308, 1e308], ["a", "b", "c"], [None, None, None],
    (), (1, 2, 3), ("link4", (0.0, 0.0, 0.0)),
    np.zeros(0), np.zeros(3), np.zeros((3, 3)), np.zeros((2, 3)), np.zeros((3, 1)),
    np.zeros((1, 1, 3)), np.full(3, NAN), np.array([1, 2, 3]), np.ones(3, dtype=bool),
    np.ones(3, dtype=complex), np.array([1, 2, 3], dtype=object), np.array(["a", "b", "c"]),
    np.array(None), np.float64(NAN), np.int64(-1), np.float32(INF), np.uint8(255),
    {}, {"x": 1}, {"a", "b"}, Opaque(), range(3), Path("/nonexistent"), print, slice(1, 2),
]  # fmt: skip


def bad(rng: random.Random) -> Any:
    """A fresh bad value (copied: the API may keep or write into what it is given)."""
    value = rng.choice(BAD)
    try:
        return copy.deepcopy(value)
    except Exception:
        return value


def maybe(rng: random.Random, valid: Any, p_bad: float = 0.3) -> Any:
    """``valid`` (or one drawn from a list of valid values), or a bad value with ``p_bad``."""
    if rng.random() < p_bad:
        return bad(rng)
    if isinstance(valid, list):
        return copy.deepcopy(rng.choice(valid))
    return valid


def short(value: Any, limit: int = 80) -> str:
    """A short repr (numpy arrays by shape and dtype)."""
    if isinstance(value, np.ndarray) and value.size > 4:
        text = f"ndarray(shape={value.shape}, dtype={value.dtype})"
    elif isinstance(value, mujoco.MjModel):
        text = f"MjModel(nbody={value.nbody})"
    elif isinstance(value, mujoco.MjData):
        text = f"MjData(time={value.time!r})"
    elif isinstance(value, list | tuple) and len(value) > 4:
        head = ", ".join(short(v, 20) for v in value[:3])
        text = f"{type(value).__name__}[{head}, ... x{len(value)}]"
    else:
        try:
            text = repr(value)
        except Exception as exc:  # a repr that fails is not the API's fault
            text = f"<{type(value).__name__}, repr failed: {exc}>"
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


# -- the recorder ------------------------------------------------------------------------


class Recorder:
    """Calls API functions, remembering the current one for the report."""

    def __init__(self) -> None:
        self.current = ""
        self.calls = 0
        self.steps = 0  # calls of ctrl.step
        self.deep = False  # this case reached ctrl.step
        self.pipe: Any = None

    def __call__(self, label: str, fn, *args, **kwargs):
        parts = [short(a) for a in args] + [f"{k}={short(v)}" for k, v in kwargs.items()]
        self.current = f"{label}({', '.join(parts)})"
        if len(self.current) > 400:
            self.current = self.current[:397] + "..."
        self.calls += 1
        if label == "ctrl.step":
            self.steps += 1
            self.deep = True
        if TRACE:
            print(self.current, file=sys.stderr, flush=True)
        if self.pipe is not None:  # an isolated case: the parent learns the call first
            self.pipe.write("C " + self.current.replace("\n", " ") + "\n")
            self.pipe.flush()
        return fn(*args, **kwargs)


CALL = Recorder()

# -- the worlds: models, their names and valid controllers ----------------------------------


@dataclasses.dataclass
class World:
    name: str
    model: mujoco.MjModel
    ee: str
    joints: list[str]
    obstacles: list[Any]  # valid obstacle arguments (names, (body, vertices))
    links: list[Any]  # valid LinkSpecs of the arm
    arm_bodies: list[str]
    arm_geoms: list[str]
    actuators: list[str]
    limits: np.ndarray
    keyframe: bool


TETRA = [[-0.05, -0.03, -0.05], [0.05, -0.03, -0.05], [0.0, 0.07, -0.05], [0.0, 0.0, 0.15]]


def _world(name: str, scenario: str) -> World:
    sim = neuroavoid.build_simulation(neuroavoid.load_scenario(scenario))
    m = sim.model
    arm = sim.arm
    obst_geoms = [m.geom(int(g)).name for g in sim.obstacle_geoms]
    obst_bodies = sorted({m.body(int(m.geom_bodyid[g])).name for g in sim.obstacle_geoms})
    moving = sorted({m.body(int(arm.model.jnt_bodyid[j])).name for j in arm.joint_ids})
    arm_geoms = [m.geom(i).name for i in range(m.ngeom) if m.geom(i).name in set(arm.link_names)]
    acts = [m.actuator(i).name for i in range(m.nu)]
    return World(
        name, m, arm.ee_site, list(arm.joint_names),
        obst_geoms + obst_bodies + [(b, TETRA) for b in obst_bodies],
        list(arm.links), moving, arm_geoms or ["forearm"], acts,
        np.asarray(sim.controller.velocity_limits, dtype=float), m.nkey > 0,
    )  # fmt: skip


def load_worlds() -> dict[str, World]:
    worlds = {
        "pa10": _world("pa10", "pa10-crossing"),
        "pa10-sphere": _world("pa10-sphere", "pa10-crossing-sphere"),
    }
    try:
        worlds["panda"] = _world("panda", "panda-crossing")
    except neuroavoid.NeuroavoidError:  # the Panda model is not installed: PA10 only
        pass
    return worlds


# -- value pools -------------------------------------------------------------------------

CONFIG_VALID: dict[str, list[Any]] = {
    "method": ["smooth", "hard-threshold", "none"],
    "d1": [0.03, 0.05, 0.0],
    "d2": [0.08, 0.1, 0.2],
    "eps_gpnn": [1e-4, 1e-3, 1e-5],
    "eps_idnn": [1e-4, 1e-3, 1e-5],
    "control_period": [0.001, 0.002, 0.0005],
    "reading": ["nominal", "measured", "self"],
    "normalise": [True, False],
    "obstacle_velocity": [True, False],
    "joint_limits": [True, False],
    "joint_limit_gain": [1.0, 0.0, 10.0],
    "joint_limit_margin": [0.99, 0.5, 1.0],
    "feedback_gain": [20.0, 0.0, 200.0],
    "hard_threshold": [0.1, 0.05],
    "hard_escape_speed": [0.0, 0.5],
    "distance": ["surface", "segment"],
    "idnn_tol": [1e-3, 1e-6, 1.0],
    "orientation": [False, True],
    "blocked_tolerance": [0.05, 0.5],
    "blocked_time": [0.025, 0.001],
    "broad_phase": [True, False],
    "broad_phase_margin": [0.05, 0.0, 1.0],
    "self_collision": [False, True],
    "self_pairs": [(), (("upper_arm", "hand"),)],
    "self_exclude": [(), (("upper_arm", "hand"),)],
    "self_d1": [0.02, 0.01],
    "self_d2": [0.06, 0.1],
    "max_joint_accel": [INF, 50.0, 1e-3],
}
CONFIG_BAD_EXTRA: list[Any] = [
    (("upper_arm",),), (("upper_arm", "nonexistent"),), (("upper_arm", "upper_arm"),),
    "upper_arm", [("a", "b", "c")], ((1, 2),), (("hand", None),),
]  # fmt: skip


def config_kwargs(rng: random.Random, p_bad: float) -> dict[str, Any]:
    fields = [f.name for f in dataclasses.fields(neuroavoid.ControllerConfig)]
    chosen = rng.sample(fields, rng.randint(0, min(6, len(fields))))
    kwargs = {}
    for name in chosen:
        valid = CONFIG_VALID.get(name, [None])
        if rng.random() < p_bad:
            pool_extra = name in ("self_pairs", "self_exclude") and rng.random() < 0.5
            kwargs[name] = copy.deepcopy(rng.choice(CONFIG_BAD_EXTRA)) if pool_extra else bad(rng)
        else:
            kwargs[name] = copy.deepcopy(rng.choice(valid))
    return kwargs


def valid_config(rng: random.Random, orientation: bool | None = None) -> Any:
    """A ControllerConfig the constructor accepts (retrying random valid subsets)."""
    for _ in range(20):
        kwargs = config_kwargs(rng, 0.0)
        if orientation is not None:
            kwargs["orientation"] = orientation
        try:
            return neuroavoid.ControllerConfig(**kwargs)
        except neuroavoid.NeuroavoidError:
            continue
    return neuroavoid.ControllerConfig(orientation=bool(orientation))


def random_polytope(rng: random.Random, world: World) -> Any:
    r = rng.random()
    if r < 0.5:
        return Polytope.from_vertices(TETRA)
    if r < 0.7:
        return Polytope.box([0.05, 0.04, 0.03])
    choices: list[Any] = [
        lambda: None,
        lambda: Polytope(A=np.full((4, 3), NAN), e=np.ones(4)),
        lambda: Polytope(A=np.zeros((0, 3)), e=np.zeros(0)),
        lambda: Polytope(A=np.eye(3), e=np.ones(3)),  # unbounded
        lambda: Polytope(A=np.ones((4, 2)), e=np.ones(4)),
        lambda: Polytope(A=np.vstack([np.eye(3), -np.eye(3)]), e=-np.ones(6)),  # empty
        lambda: Polytope(A=np.vstack([np.eye(3), -np.eye(3)]), e=np.full(6, 1e300)),
        lambda: Polytope(A=np.vstack([np.eye(3), -np.eye(3)]), e=np.full(6, INF)),
        lambda: Polytope(A="abc", e=None),
        lambda: Polytope(A=np.ones((4, 3), dtype=complex), e=np.ones(4)),
        lambda: Polytope(A=np.vstack([np.eye(3), -np.eye(3)]), e=np.ones(6), vertices=[[NAN] * 3]),
        lambda: Polytope(A=rng_normals(rng, 3000), e=np.full(3000, 0.05)),
        lambda: CALL("Polytope.from_vertices", Polytope.from_vertices, bad(rng)),
        lambda: CALL("Polytope.box", Polytope.box, bad(rng)),
        lambda: CALL("Polytope.from_halfspaces", Polytope.from_halfspaces, bad(rng), bad(rng)),
    ]
    return rng.choice(choices)()


def rng_normals(rng: random.Random, n: int) -> np.ndarray:
    a = np.random.default_rng(rng.randrange(2**32)).normal(size=(n, 3))
    return a / np.linalg.norm(a, axis=1)[:, None]


def obstacle_frame(rng: random.Random, world: World) -> ObstacleFrame:
    m = world.model
    geom_obst = [g for g in world.obstacles if isinstance(g, str)]
    gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, geom_obst[0]) if geom_obst else 0
    bid = int(m.geom_bodyid[gid])
    arm_bid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, world.arm_bodies[-1])
    arm_gid = max(0, mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, world.arm_geoms[0]))
    kind = maybe(rng, ["geom", "body"], 0.15)
    ids_valid = [gid] if isinstance(kind, str) and kind == "geom" else [bid]
    ids_odd = [0, arm_bid, arm_gid, 10**7, -5, m.nbody, m.ngeom, m.nbody - 1, m.ngeom - 1,
               2**63, np.int64(gid), True, float(gid), NAN]  # fmt: skip
    fid = rng.choice(ids_valid) if rng.random() < 0.55 else copy.deepcopy(rng.choice(ids_odd))
    shape = maybe(rng, ["polytope", "polytope", "sphere", "capsule"], 0.15)
    sizes = [(0.05, 0.0), (0.05, 0.1), (0.0, 0.0), (NAN, 0.0), (-0.05, 0.0), (0.05, -1.0),
             (INF, 0.0), (1e308, 1e308), (0.05,), (0.05, 0.1, 0.2), (1j, 0), "ab", None,
             np.array([0.05, NAN]), (1e-300, 0.0), (10**7, 10**7), (2**63, 0)]  # fmt: skip
    size = rng.choice(sizes[:2]) if rng.random() < 0.5 else copy.deepcopy(rng.choice(sizes))
    approx = maybe(rng, [0.0, 0.003], 0.3)
    name = maybe(rng, ["frame", "tetra"], 0.2)
    poly = random_polytope(rng, world)
    args = (name, kind, fid, poly, approx, shape, size)
    return CALL("ObstacleFrame", ObstacleFrame, *args)


def obstacles_arg(rng: random.Random, world: World) -> Any:
    r = rng.random()
    if r < 0.5:
        k = rng.randint(1, min(3, len(world.obstacles)))
        return copy.deepcopy(rng.sample(world.obstacles, k))
    if r < 0.6:
        return []
    if r < 0.7:
        return [obstacle_frame(rng, world)]
    body = next(o[0] for o in world.obstacles if isinstance(o, tuple))
    odd = [
        None, "tetrahedron", b"tetrahedron", [None], [1], [10**7], [world.arm_bodies[-1]],
        [world.arm_geoms[0]], ["floor"], ["world"], ["nonexistent"], [""],
        [(world.arm_bodies[-1], TETRA)], [("nonexistent", TETRA)], [("world", TETRA)],
        [(body, bad(rng))], [(body, TETRA[:3])], [(body, [[0, 0, 0]] * 4)],
        [(body, np.zeros((4, 3, 1)))], [(body, [[1e308, 0, 0]] + TETRA[1:])], [(body,)],
        [(body, TETRA, 1)], [[body, TETRA]], [(bad(rng), TETRA)],
        {"tetrahedron": 1}, Opaque(), 5, [world.obstacles[0]] * 40, [bad(rng)],
    ]  # fmt: skip
    return copy.deepcopy(rng.choice(odd))


def link_spec(rng: random.Random, world: World) -> Any:
    base = rng.choice(world.links)
    kwargs = dataclasses.asdict(base)
    body = world.arm_bodies[-1]
    odd = {
        "name": [None, "", 5],
        "start": ["nonexistent", (body, (0.0, 0.0, 0.0)), (body, (NAN, 0.0, 0.0)),
                  (body, (0.0, 0.0)), ("nonexistent", (0, 0, 0)), (body,), None, 7, world.ee],
        "end": [None, (body, (0.0, 0.0, 0.1)), kwargs["start"], "nonexistent",
                (body, (INF, 0.0, 0.0)), (body, "xyz"), world.ee],
        "radius": [0.0, -0.01, NAN, INF, 1e308, 10**7, "0.1", None, 1j],
        "body": [None, body, "nonexistent", "world", 5],
        "geom": [None, "#3", "#10000000", "#-5", "#x", "nonexistent", "floor", 3],
        "hull": [True, False, NAN, "yes", None],
    }  # fmt: skip
    for key in rng.sample(list(kwargs), rng.randint(0, 3)):
        kwargs[key] = copy.deepcopy(rng.choice(odd[key])) if rng.random() < 0.7 else bad(rng)
    return CALL("LinkSpec", neuroavoid.LinkSpec, **kwargs)


def links_arg(rng: random.Random, world: World) -> Any:
    r = rng.random()
    if r < 0.45:
        return rng.choice([None, "geoms", "capsules", list(world.links)])
    if r < 0.75:
        specs = list(world.links)
        specs[rng.randrange(len(specs))] = link_spec(rng, world)
        return specs
    if r < 0.85:
        return [link_spec(rng, world) for _ in range(rng.randint(0, 3))]
    return rng.choice([[], "hulls", "", [None], [world.links[0]] * 50, bad(rng)])


def joints_arg(rng: random.Random, world: World) -> Any:
    j = world.joints
    options = [None, list(j), list(j), tuple(j), list(reversed(j)), j[:1], j[:3], j[:-1],
               j + j[:1], j + ["nonexistent"], [0, 1, 2, 3, 4, 5, 6], "".join(j), j[0],
               [None] * len(j), [b"j1"] * len(j), j * 10, []]  # fmt: skip
    return copy.deepcopy(rng.choice(options)) if rng.random() < 0.8 else bad(rng)


def limits_arg(rng: random.Random, world: World) -> Any:
    n = len(world.joints)
    options = [None, list(world.limits), np.ones(n), [1] * n, [1.0] * (n - 1), [1.0] * (n + 1),
               [NAN] * n, [INF] * n, [-1.0] * n, [0.0] * n, [1e308] * n, [1e-300] * n,
               np.ones(n, dtype=complex), np.ones(n, dtype=object), np.ones(n, dtype=bool),
               np.ones((n, 1)), ["1"] * n, [10**7] * n, [2**63] * n, 2.0]  # fmt: skip
    return copy.deepcopy(rng.choice(options)) if rng.random() < 0.85 else bad(rng)


def actuators_arg(rng: random.Random, world: World) -> Any:
    n = len(world.joints)
    acts = world.actuators
    options = [None, None, list(range(n)), acts[:n], [int(i) for i in np.arange(n)],
               list(np.arange(n)), [10**7] * n, [-5] * n, [2**63] * n, [-(2**63)] * n,
               ["nonexistent"] * n, [0] * n, [1.5] * n, [True] * n, acts[: n - 1],
               list(range(n)) + [0], [None] * n, [b"a1"] * n, "a1"]  # fmt: skip
    return copy.deepcopy(rng.choice(options)) if rng.random() < 0.85 else bad(rng)


def exclude_arg(rng: random.Random, world: World) -> Any:
    options = [(), (), [world.arm_geoms[-1]], ["#3"], ["#10000000"], ["#-5"], ["#"],
               ["#1.5"], world.arm_geoms[-1], ["nonexistent"], [None], [3],
               list(world.arm_geoms)]  # fmt: skip
    return copy.deepcopy(rng.choice(options)) if rng.random() < 0.85 else bad(rng)


# -- cases -------------------------------------------------------------------------------


def case_config(rng: random.Random, worlds: dict[str, World]) -> None:
    CALL("ControllerConfig", neuroavoid.ControllerConfig, **config_kwargs(rng, 0.4))


def controller_kwargs(rng: random.Random, world: World) -> dict[str, Any]:
    kwargs: dict[str, Any] = {}
    p = 0.35  # each keyword given with this probability
    if rng.random() < 0.5:
        if rng.random() < 0.7:
            kwargs["config"] = valid_config(rng)
        else:
            try:
                kwargs["config"] = neuroavoid.ControllerConfig(**config_kwargs(rng, 0.2))
            except Exception:
                kwargs["config"] = bad(rng)
    for key, make in [
        ("joints", joints_arg), ("links", links_arg), ("velocity_limits", limits_arg),
        ("actuators", actuators_arg), ("exclude_geoms", exclude_arg),
    ]:  # fmt: skip
        if rng.random() < p:
            kwargs[key] = make(rng, world)
    if rng.random() < p:
        kwargs["max_error"] = maybe(rng, [0.003, 0.01, 0.001], 0.5)
    if rng.random() < p:
        kwargs["exact_shapes"] = maybe(rng, [True, False], 0.3)
    return kwargs


def make_data(world: World) -> mujoco.MjData:
    data = mujoco.MjData(world.model)
    if world.keyframe:
        mujoco.mj_resetDataKeyframe(world.model, data, 0)
    mujoco.mj_forward(world.model, data)
    return data


def case_controller(rng: random.Random, worlds: dict[str, World]) -> None:
    world = rng.choice(list(worlds.values()))
    if rng.random() < 0.5:  # gentle: all valid but (at most) one keyword, to reach the steps
        model, ee = world.model, world.ee
        obstacles = [o for o in world.obstacles if rng.random() < 0.6]
        kwargs = controller_kwargs(rng, world)
        kwargs = dict(rng.sample(sorted(kwargs.items(), key=lambda kv: kv[0]), min(1, len(kwargs))))
    else:
        model = world.model if rng.random() < 0.9 else rng.choice([None, "scene.xml", bad(rng)])
        ee = maybe(rng, [world.ee], 0.2)
        obstacles = obstacles_arg(rng, world)
        kwargs = controller_kwargs(rng, world)
    ctrl = CALL("Controller", neuroavoid.Controller, model, ee, obstacles, **kwargs)
    run_steps(rng, world, ctrl, make_data(world), rng.randint(1, 4), p_bad=0.15)


def step_args(rng: random.Random, world: World, ctrl, data, p_bad: float) -> dict[str, Any]:
    n_obst = len(ctrl.obstacles)
    orient = bool(ctrl.config.orientation)
    site = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_SITE, world.ee)
    here = data.site_xpos[site].copy() if site >= 0 else np.array([0.3, 0.0, 0.6])
    pos = [here + 0.01, here, here + np.array([0.5, -0.5, 0.5]), here + 1e-6, [0.3, 0.3, 0.6]]
    args: dict[str, Any] = {"target_pos": maybe(rng, pos, p_bad)}
    if rng.random() < 0.7:
        args["target_vel"] = maybe(rng, [np.zeros(3), [0.01, 0.0, -0.01], (0, 0, 0)], p_bad)
    rot_valid = [np.eye(3), np.eye(3).ravel(), data.site_xmat[site].reshape(3, 3).copy()]
    if orient or rng.random() < 0.1:
        args["target_rot"] = maybe(rng, rot_valid, p_bad)
        if rng.random() < 0.5:
            args["target_angvel"] = maybe(rng, [np.zeros(3), [0.0, 0.1, 0.0]], p_bad)
    if rng.random() < 0.3:
        vel_odd = [np.zeros((n_obst + 1, 3)), np.full((n_obst, 3), NAN),
                   np.full((n_obst, 3), 1e308), np.zeros(3 * n_obst), np.zeros((n_obst, 2)),
                   np.zeros((0, 3))]  # fmt: skip
        if rng.random() < 0.5:
            args["obstacle_vel"] = maybe(
                rng, [np.zeros((n_obst, 3)), [[0.1, 0, 0]] * n_obst], p_bad
            )
        else:
            args["obstacle_vel"] = copy.deepcopy(rng.choice(vel_odd))
    if rng.random() < 0.3:
        args["kinematics"] = maybe(rng, [True, False], 0.4)
    return args


TIME_STEPS = [-0.5, 0.0, 1e-9, 1.5, 2.0, 3.0, 0.999999, 1e6, -1e6, NAN, INF, -INF, 1e-300]


def perturb(rng: random.Random, world: World, data: mujoco.MjData) -> None:
    """Make ``data`` odd: NaN, infinite or huge positions, velocities or mocap poses."""
    field = rng.choice(["qpos", "qvel", "mocap_pos", "mocap_quat", "ctrl", "time"])
    array = getattr(data, field)
    value = rng.choice([NAN, INF, -INF, 1e300, -1e300, 1e6, 0.0])
    if field == "time":
        data.time = value
    elif array.size:
        array.flat[rng.randrange(array.size)] = value


def run_steps(rng, world: World, ctrl, data, count: int, p_bad: float) -> None:
    period = float(ctrl.config.control_period)
    for _ in range(count):
        if rng.random() < 0.05:
            perturb(rng, world, data)
        target = data
        if rng.random() < p_bad * 0.3:
            other = rng.choice(list(WORLDS.values()))
            target = rng.choice([None, world.model, 5, mujoco.MjData(other.model), bad(rng)])
        args = step_args(rng, world, ctrl, data, p_bad)
        out = CALL("ctrl.step", ctrl.step, target, **args)
        if rng.random() < 0.3:
            wrong = [out, out, None, out.qdot, list(out.qdot), "qdot", Opaque(), {"qdot": 1},
                     out._replace(qdot=np.zeros(2)), out._replace(qdot=np.full(len(out.qdot), NAN)),
                     out._replace(qdot=None), out._replace(qdot="abc"), tuple(out)]  # fmt: skip
            CALL("ctrl.apply", ctrl.apply, data, copy.deepcopy(rng.choice(wrong)))
        if rng.random() < 0.5 and period == world.model.opt.timestep:
            mujoco.mj_step(world.model, data)  # advances data.time by one period
        elif rng.random() < 0.85:
            data.time += period
        else:
            data.time += rng.choice(TIME_STEPS) * (period if rng.random() < 0.7 else 1.0)


# Controllers built once (valid ones, orientation on and off) for the step cases.
PERSISTENT: dict[tuple[str, bool, int], tuple[Any, mujoco.MjData]] = {}


def persistent(rng: random.Random, world: World, orientation: bool) -> tuple[Any, Any]:
    key = (world.name, orientation, rng.randrange(2))
    if key not in PERSISTENT:
        config = neuroavoid.ControllerConfig(orientation=orientation)
        obstacles = [o for o in world.obstacles if isinstance(o, str)][:1]
        ctrl = neuroavoid.Controller(world.model, world.ee, obstacles, config)
        PERSISTENT[key] = (ctrl, make_data(world))
    return PERSISTENT[key]


def case_step(rng: random.Random, worlds: dict[str, World]) -> None:
    world = rng.choice(list(worlds.values()))
    if rng.random() < 0.6:
        ctrl, data = persistent(rng, world, rng.random() < 0.5)
        if rng.random() < 0.1:
            data = make_data(world)  # a new episode
    else:
        config = valid_config(rng)
        obstacles = [o for o in world.obstacles if rng.random() < 0.7]
        ctrl = CALL("Controller", neuroavoid.Controller, world.model, world.ee, obstacles, config)
        data = make_data(world)
    run_steps(rng, world, ctrl, data, rng.randint(1, 6), p_bad=0.35)


def case_array(rng: random.Random, worlds: dict[str, World]) -> None:
    world = rng.choice(list(worlds.values()))
    ctrl, _ = persistent(rng, world, rng.random() < 0.5)
    names = ["L", "b", "qdot", "dist", "O", "C", "J", "target", "farkas"]
    name = maybe(rng, names, 0.6)
    CALL("ctrl.array", ctrl.array, name)
    if rng.random() < 0.3:
        CALL("ctrl.farkas", ctrl.farkas)
    if rng.random() < 0.3:
        CALL("ctrl.pairs", lambda: ctrl.pairs)


def case_frame(rng: random.Random, worlds: dict[str, World]) -> None:
    world = rng.choice(list(worlds.values()))
    frame = obstacle_frame(rng, world)
    obstacles = [frame] if rng.random() < 0.7 else [frame, *world.obstacles[:1]]
    config = valid_config(rng) if rng.random() < 0.5 else None
    ctrl = CALL("Controller", neuroavoid.Controller, world.model, world.ee, obstacles, config)
    run_steps(rng, world, ctrl, make_data(world), rng.randint(1, 4), p_bad=0.1)


def case_links(rng: random.Random, worlds: dict[str, World]) -> None:
    world = rng.choice(list(worlds.values()))
    links = links_arg(rng, world)
    obstacles = [o for o in world.obstacles if isinstance(o, str)][:1]
    ctrl = CALL("Controller", neuroavoid.Controller, world.model, world.ee, obstacles, links=links)
    run_steps(rng, world, ctrl, make_data(world), rng.randint(1, 3), p_bad=0.1)


def sources(tmp: Path) -> dict[str, Any]:
    folder = tmp / "folder.xml"
    folder.mkdir(exist_ok=True)
    files = {
        "text.xml": "this is not XML at all\n",
        "empty.xml": "",
        "other.xml": "<a><b/></a>",
        "nojoints.xml": "<mujoco><worldbody><body name='b'><geom size='0.1'/></body>"
        "</worldbody></mujoco>",
        "broken.xml": "<mujoco><worldbody><body>",
        "binary.xml": "\x00\x01\x02\xff",
        "notes.txt": "plain text",
    }
    out: dict[str, Any] = {}
    for name, text in files.items():
        path = tmp / name
        path.write_text(text, encoding="latin-1")
        out[name] = path
    out["folder"] = folder
    out["missing"] = tmp / "missing.xml"
    return out


def case_prepare(rng: random.Random, worlds: dict[str, World]) -> None:
    world = worlds["pa10"]
    r = rng.random()
    if r < 0.4:
        source: Any = rng.choice([PA10_SCENE, str(PA10_SCENE)])
    elif r < 0.5:
        source = mujoco.MjSpec.from_file(str(PA10_SCENE))
    elif r < 0.85:
        source = rng.choice(list(SOURCES.values()))
        source = str(source) if rng.random() < 0.5 else source
    else:
        source = rng.choice([None, "", b"scene.xml", 5, world.model, bad(rng)])
    ee = maybe(rng, ["ee", "link7", "ee"], 0.3)
    kwargs: dict[str, Any] = {}
    if rng.random() < 0.3:
        kwargs["joints"] = joints_arg(rng, world)
    if rng.random() < 0.3:
        kwargs["links"] = rng.choice([None, "geoms", "capsules", links_arg(rng, world)])
    if rng.random() < 0.3:
        kwargs["velocity_limits"] = limits_arg(rng, world)
    if rng.random() < 0.3:
        kwargs["kv"] = maybe(rng, [400.0, 100.0, 1.0], 0.6)
    if rng.random() < 0.3:
        kwargs["exclude_geoms"] = exclude_arg(rng, world)
    prepared = CALL("prepare_arm", neuroavoid.prepare_arm, source, ee, **kwargs)
    if rng.random() < 0.25:  # use it: compile and control the prepared arm
        model = CALL("spec.compile", prepared.spec.compile)
        ctrl = CALL(
            "Controller", neuroavoid.Controller, model, prepared.ee_site, [],
            joints=list(prepared.joints), links=list(prepared.links),
            velocity_limits=prepared.velocity_limits,
        )  # fmt: skip
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, prepared.ee_site)
        target = data.site_xpos[site] + 0.01 if site >= 0 else np.zeros(3)
        CALL("ctrl.step", ctrl.step, data, target, np.zeros(3))


def case_scenario(rng: random.Random, worlds: dict[str, World]) -> None:
    name = rng.choice(["pa10-nonexistent", "", SOURCES["text.xml"], SOURCES["folder"], bad(rng)])
    CALL("load_scenario", neuroavoid.load_scenario, name)


CASES = [
    (case_config, 10), (case_controller, 30), (case_step, 35), (case_array, 5),
    (case_frame, 12), (case_links, 10), (case_prepare, 10), (case_scenario, 3),
]  # fmt: skip
WORLDS: dict[str, World] = {}
SOURCES: dict[str, Any] = {}


def run_case(seed: int, index: int) -> tuple[str, dict[str, Any] | None]:
    """One case: its outcome (``result``, ``package_error`` or ``other``) and, for ``other``,
    the record of the call and the exception."""
    rng = random.Random(f"{seed}:{index}")
    kinds, weights = zip(*CASES, strict=True)
    kind = rng.choices(kinds, weights)[0]
    CALL.current, CALL.deep = "", False
    if TRACE:
        print(f"-- case {index}: {kind.__name__}", file=sys.stderr, flush=True)
    try:
        kind(rng, WORLDS)
        return "result", None
    except neuroavoid.NeuroavoidError:
        return "package_error", None
    except (Exception, SystemExit) as exc:
        text = " ".join(f"{type(exc).__name__}: {exc}".split())
        frame = traceback.extract_tb(exc.__traceback__)[-1]
        where = f"{Path(frame.filename).name}:{frame.lineno}"
        return "other", {"case": index, "call": CALL.current, "exception": text[:300],
                         "where": where}  # fmt: skip


def run_isolated(seed: int, index: int) -> tuple[str, dict[str, Any] | None]:
    """``run_case`` in a forked child: a signal or a hang becomes an ``other`` record (the
    child reports each call to the parent first, so the record names the call)."""
    read_fd, write_fd = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child
        os.close(read_fd)
        CALL.calls = CALL.steps = 0
        CALL.pipe = os.fdopen(write_fd, "w", buffering=1)
        kind, record = run_case(seed, index)
        counts = [CALL.calls, CALL.steps, CALL.deep]
        CALL.pipe.write("R " + json.dumps([kind, record, counts]) + "\n")
        CALL.pipe.flush()
        os._exit(0)
    os.close(write_fd)
    last, result, deadline = "", None, time.monotonic() + CASE_LIMIT_S
    with os.fdopen(read_fd) as pipe:
        buffer = ""
        while time.monotonic() < deadline:
            ready, _, _ = select.select([pipe], [], [], max(0.0, deadline - time.monotonic()))
            if not ready:
                break
            chunk = os.read(pipe.fileno(), 65536).decode(errors="replace")
            if not chunk:
                break
            buffer += chunk
            *lines, buffer = buffer.split("\n")
            for line in lines:
                if line.startswith("C "):
                    last = line[2:]
                elif line.startswith("R "):
                    result = json.loads(line[2:])
    hung = result is None and time.monotonic() >= deadline
    if hung:
        os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    if result is not None:
        calls, steps, deep = result[2]
        CALL.calls, CALL.steps, CALL.deep = CALL.calls + calls, CALL.steps + steps, deep
        return result[0], result[1]
    if hung:
        what = f"hang: no answer within {CASE_LIMIT_S} s"
    elif os.WIFSIGNALED(status):
        what = f"signal {signal.Signals(os.WTERMSIG(status)).name}"
    else:
        what = f"child exited with code {os.waitstatus_to_exitcode(status)}"
    return "other", {"case": index, "call": last, "exception": what, "where": "signal"}


def main(argv: list[str]) -> int:
    isolate = "--isolate" in argv
    argv = [a for a in argv if a != "--isolate"]
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    seed, count = int(argv[0]), int(argv[1])
    faulthandler.enable()
    warnings.simplefilter("ignore")  # warnings are allowed; exceptions are what is tested
    WORLDS.update(load_worlds())
    outcome: dict[str, Any] = {"result": 0, "package_error": 0, "other": []}
    deep = 0  # cases that reached ctrl.step (a valid controller, then maybe bad steps)
    slowest = (0.0, -1)  # (seconds, case)
    with tempfile.TemporaryDirectory() as tmp:
        SOURCES.update(sources(Path(tmp)))
        for index in range(count):
            started = time.monotonic()
            if isolate:
                kind, record = run_isolated(seed, index)
            else:
                faulthandler.dump_traceback_later(CASE_LIMIT_S, exit=True)
                try:
                    kind, record = run_case(seed, index)
                finally:
                    faulthandler.cancel_dump_traceback_later()
            deep += CALL.deep
            slowest = max(slowest, (round(time.monotonic() - started, 3), index))
            if record is None:
                outcome[kind] += 1
            else:
                outcome["other"].append(record)
    outcome["api_calls"], outcome["step_calls"], outcome["deep_cases"] = (
        CALL.calls,
        CALL.steps,
        deep,
    )
    outcome["slowest_case_s"], outcome["slowest_case"] = slowest
    outcome["seed"], outcome["count"] = seed, count
    print(json.dumps(outcome))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))

"""Controller parameters and all their checks (every loop gets the same errors, at construction)."""

from __future__ import annotations

import difflib
import functools
import math
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from typing import Any

from neuroavoid.control.limits import accel_limits, check_accel, check_max_steps
from neuroavoid.control.modes import Method, Reading
from neuroavoid.control.smoothing import check_thresholds
from neuroavoid.errors import NeuroavoidError, ParameterError

__all__ = [
    "METHODS",
    "READINGS",
    "DISTANCES",
    "ControllerConfig",
    "NoRedundancyWarning",
    "accel_limits",
    "check_redundancy",
]

#: The texts of neuroavoid.control.modes' Method and Reading (plain strings).
METHODS = tuple(m.value for m in Method)
READINGS = tuple(r.value for r in Reading)
DISTANCES = ("segment", "surface")
_BOOLS = (
    "normalise", "obstacle_velocity", "joint_limits", "orientation", "broad_phase",
    "self_collision", "self_narrow", "idnn_predict",
)  # fmt: skip
#: Keys whose value is a list of [link, link] name pairs.
_PAIRS = ("self_pairs", "self_exclude")
_TEXT = {"method": METHODS, "reading": READINGS, "distance": DISTANCES}


def _finite(value: float) -> bool:
    """Whether a number is finite (an int too large for a float is not)."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


@dataclass(frozen=True)
class ControllerConfig:
    """Controller parameters, with the paper's values as defaults where it gives them.  Every
    value is checked here; an unknown key is a :class:`ParameterError` listing the valid ones.

    Attributes:
        method: ``smooth`` (the paper), ``hard-threshold`` (reference [3]) or ``none``.
        d1, d2: inner and outer safety thresholds [m] (paper: 0.05, 0.10).
        eps_gpnn, eps_idnn: network time scales [s] (paper: 1e-4).  A tick runs each
            network for the control period at its stable Euler step, at most 2,000 steps
            (``MAX_GPNN_STEPS``, ``MAX_IDNN_STEPS``; a hull pair 36): a time scale so small
            that the period needs more covers less network time than the period.
        control_period: [s] (1 ms).
        reading: how ``b_hat`` is read: ``nominal`` (default, chosen by measurement),
            ``measured`` or ``self`` (see ``neuroavoid.reference.constraints``).
        normalise: divide escape rows by |OC| (same QP, faster dual dynamics).
        obstacle_velocity: bound the approach speed relative to the moving obstacle.
        joint_limits: fold joint position limits into the velocity box,
            ``h = min(qdot_max, k (a q_max - q))``, ``l = max(qdot_min, k (a q_min - q))``.
        joint_limit_gain: ``k`` [1/s].  joint_limit_margin: ``a``.
        feedback_gain: ``K`` [1/s] of the task-space feedback ``rdot_d + K (r_d - r)``
            (0 = the paper's open-loop ``rdot_d``).
        hard_threshold: distance below which the hard-threshold rows act [m].
        hard_escape_speed: ``c`` of reference [3] (normalised rows: [m/s]).
        distance: ``surface`` (default: d1, d2 and the threshold apply to the distance from
            the link's surface, the segment distance minus the link's radius) or ``segment``
            (the paper's reading: to the segment distance; the bundled PA10 scenarios say so).
            Under ``segment`` a d1 below a link's radius lies inside that link: the
            :class:`Controller` warns (:class:`ThresholdInsideLinkWarning`).
        orientation: track the end-effector orientation too (m = 6: the rotational Jacobian
            rows and the feedback ``omega_d + K e_o``, ``e_o`` the rotation vector from the
            actual to the desired orientation); default off (the paper: position, m = 3).
        idnn_tol: the accepted error of a tick's command [rad/s]: every tick the network's
            output is checked against the exact solution of (8) (a dense active-set solve);
            within ``idnn_tol`` (inf-norm) the network's command stands (``ok``), farther the
            exact one is sent (``lagging``) and the network restarts from its multipliers.
        idnn_predict: start each tick's network from a linear prediction of its state,
            ``2 x_k - x_{k-1}`` (``x`` the multipliers ``rho`` of the rows present in both
            previous ticks, clipped at 0, and ``sigma``), where the two previous ticks were
            solved (ok or lagging); else from ``x_k``, as the paper's network does.  The
            carried equilibrium moves every tick as the obstacles and the task do, and a
            first-order network started from the last one stays behind it; the prediction
            halves the lagging ticks of the cluttered scenes (docs/reproduction.md).  The
            exact check is the same either way.  False: the paper's network.
        idnn_max_steps: the most Euler steps of one tick's network.  It runs the period's
            steps (``control_period / eps_idnn`` time constants); where its command is then
            farther than ``idnn_tol`` from the exact solution, it goes on at the same step,
            in rounds of the period's count, until it is within ``idnn_tol`` (``ok``) or this
            many steps are done in all (``lagging``: the exact command is sent, as before),
            or until its error no longer shrinks fast enough to get within ``idnn_tol`` in the
            steps left (after 16 rounds; a lagging tick's command and state are the exact
            solution's, so the rest of the budget would change nothing).
            The network, its equilibrium and the check are unchanged; only ticks that would
            lag pay (the tick's p99 grew by up to about 300 us on the bundled scenes, its
            p50 not: docs/reproduction.md).  0 (or fewer than the period's steps): the period
            alone, the paper's network.  At most ``limits.MAX_IDNN_EXTRA``.
        broad_phase: a pair whose distance is certainly more than its threshold (d2, or the
            hard threshold) plus ``broad_phase_margin`` [m] (a bound from the obstacle's
            bounding ball) does not run its GPNN that tick: it cannot give an escape row, and
            its reported distance is that bound (never above the true one).  The network
            resumes from its paused state when the pair comes nearer.
        blocked_tolerance, blocked_time: a joint is reported *blocked* when its measured
            velocity differs from the previous command by more than ``blocked_tolerance``
            [rad/s] + 20 % of the command for ``blocked_time`` [s] in a row: something (a
            contact, a joint stop) holds the arm, and the avoidance it computes is not what
            happens.  The velocity servos follow a command within a few ms (measured: at
            most 12 ms of larger deviations after a contact or a hard-threshold step), so
            the default 25 ms does not fire on servo lag.
        max_joint_accel: [rad/s^2] the most a joint's command may change per second: each
            tick's velocity box is narrowed to within ``max_joint_accel * control_period`` of
            the last command (the first tick: of the measured velocity, clipped to the joint's
            speed limit), so no command differs
            from the last by more than that; where the escape rows then cannot be met the tick
            is ``unsafe`` (least violation).  Default 50 rad/s^2 (0.05 rad/s per 1 ms tick),
            measured: on 20 random PA10 crossings and every bundled scenario but the two
            cluttered ones the outcomes are those without a limit, while the escapes'
            one-tick jumps of up to 8.8 rad/s are spread over ticks (docs/reproduction.md);
            inf: no limit.  A list gives one limit per joint of the arm, in the chain's order
            (a datasheet's: a Franka arm's are 15, 7.5, 10, 12.5, 15, 20, 20 rad/s^2), each
            > 0 or inf (:func:`accel_limits`).
        self_collision: add escape rows between pairs of the arm's own link pieces
            (``neuroavoid.control.self_pairs``): closest points of the two segments in closed
            form (a pair with a hull piece: the hull network's points on the two pieces and
            its certified distance, ``neuroavoid/control/_self.c``), the row on their
            relative Jacobian, smoothed by s(d) between ``self_d1`` and ``self_d2``.  On by
            default (docs/reproduction.md, "Self-collision on by default": the bundled
            scenarios measured both ways); the PA10 cannot fold into itself, so its runs are
            the same either way.  The rows use the smooth bound with the same ``reading``
            and ``normalise`` as the obstacle rows, also with the hard-threshold method;
            none with method ``none``.
        self_pairs: the pairs, as ``(link name, link name)``; empty (default): every pair of
            links that are not adjacent in the chain and whose geoms the model's
            ``<contact><exclude>`` elements do not keep apart (as MuJoCo does; contype and
            conaffinity bits are not read, since a model that turns its links' collisions off
            leaves the rows the only guard); a pair named here is kept either way.
        self_exclude: pairs left out (of ``self_pairs`` or of the default).
        self_d1, self_d2: thresholds [m] of the self rows, on the *surface* distance of the
            two pieces (segment distance minus both radii; a hull pair's certified distance),
            whatever ``distance`` says.
        self_narrow: a self pair already inside ``self_d2`` at the first tick (two pieces
            close by construction, across a short link) has its band narrowed until it has
            been outside ``self_d2``: outer threshold ``d = min(s, max(self_d1, self_d2 /
            3))`` (``s`` the largest distance the pair has had since the first tick), inner
            ``d self_d1 / self_d2``, so that its row neither holds the arm where it starts
            nor lets the pair close in to contact (:meth:`Controller.self_narrowed` names
            them).  False: every pair has the full band from the start.
    """

    method: str = "smooth"
    d1: float = 0.05
    d2: float = 0.10
    eps_gpnn: float = 1e-4
    eps_idnn: float = 1e-4
    control_period: float = 1e-3
    reading: str = "nominal"
    normalise: bool = True
    obstacle_velocity: bool = True
    joint_limits: bool = True
    joint_limit_gain: float = 1.0
    joint_limit_margin: float = 0.99
    feedback_gain: float = 20.0
    hard_threshold: float = 0.10
    hard_escape_speed: float = 0.0
    distance: str = "surface"
    idnn_tol: float = field(default=1e-3)
    idnn_predict: bool = True
    orientation: bool = False
    blocked_tolerance: float = 0.05
    blocked_time: float = 0.025
    broad_phase: bool = True
    broad_phase_margin: float = 0.05
    self_collision: bool = True
    self_pairs: tuple[tuple[str, str], ...] = ()
    self_exclude: tuple[tuple[str, str], ...] = ()
    self_d1: float = 0.01
    self_d2: float = 0.03
    self_narrow: bool = True
    max_joint_accel: float | tuple[float, ...] = 50.0
    idnn_max_steps: int = 2000

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "max_joint_accel":
                object.__setattr__(self, f.name, check_accel(value))
            elif f.name == "idnn_max_steps":
                object.__setattr__(self, f.name, check_max_steps(value, f.name))
            elif f.name in _PAIRS:
                object.__setattr__(self, f.name, check_pairs(value, f.name))
            elif f.name in _TEXT:
                if not isinstance(value, str) or value not in _TEXT[f.name]:
                    raise ParameterError(
                        f"unknown {f.name} {value!r}; choose one of {_TEXT[f.name]}"
                    )
            elif f.name in _BOOLS:
                if not isinstance(value, bool):
                    raise ParameterError(
                        f"{f.name} must be true or false, got {value!r} ({type(value).__name__})"
                    )
            elif isinstance(value, bool) or not isinstance(value, int | float):
                raise ParameterError(
                    f"{f.name} must be a number, got {value!r} ({type(value).__name__})"
                )
            elif not _finite(value):
                raise ParameterError(f"{f.name} must be finite, got {value}")
        check_thresholds(self.d1, self.d2)
        try:
            check_thresholds(self.self_d1, self.self_d2)
        except ParameterError as exc:
            raise ParameterError(f"self_d1, self_d2: {exc}") from None
        for name in ("eps_gpnn", "eps_idnn", "control_period"):
            value = getattr(self, name)
            if not value > 0:
                raise ParameterError(f"{name} must be a positive number of seconds, got {value}")
        if not self.idnn_tol > 0:
            raise ParameterError(
                f"idnn_tol must be > 0 [rad/s] (the accepted command error), got {self.idnn_tol}"
            )
        if not 0 < self.joint_limit_margin <= 1:
            raise ParameterError(
                f"joint_limit_margin must be in (0, 1], got {self.joint_limit_margin}"
            )
        if not (self.blocked_tolerance > 0 and self.blocked_time > 0):
            raise ParameterError(
                f"blocked_tolerance [rad/s] and blocked_time [s] must be > 0, got "
                f"{self.blocked_tolerance}, {self.blocked_time}"
            )
        if self.joint_limit_gain <= 0 or self.feedback_gain < 0:
            raise ParameterError(
                f"joint_limit_gain must be > 0 and feedback_gain >= 0, got "
                f"{self.joint_limit_gain}, {self.feedback_gain}"
            )
        if not self.broad_phase_margin >= 0:
            raise ParameterError(
                f"broad_phase_margin must be >= 0 [m], got {self.broad_phase_margin}"
            )
        if not self.hard_threshold > 0:
            raise ParameterError(
                f"hard_threshold must be a positive distance [m], got {self.hard_threshold}"
            )
        if not self.hard_escape_speed >= 0:
            raise ParameterError(
                f"hard_escape_speed (c of reference [3]) must be >= 0 [m/s], got "
                f"{self.hard_escape_speed}; a negative c would let links approach"
            )

    @property
    def m_task(self) -> int:
        """The task's dimension: 6 with ``orientation`` (position and orientation), else 3."""
        return 6 if self.orientation else 3

    @property
    def reach(self) -> float:
        """[m] The distance below which a pair can give an escape row: ``d2``, or
        ``hard_threshold`` with the hard-threshold method."""
        return self.hard_threshold if self.method == "hard-threshold" else self.d2

    @property
    def broad_phase_reach(self) -> float:
        """[m] :attr:`reach` plus ``broad_phase_margin``: a pair certainly farther does not
        run its GPNN that tick (with ``broad_phase``)."""
        return self.reach + self.broad_phase_margin


_FIELDS = tuple(f.name for f in fields(ControllerConfig))


def check_config_keys(args: tuple[Any, ...], kwargs: dict[str, Any]) -> None:
    """Refuse what the dataclass's ``__init__`` would refuse with a TypeError: an unknown key
    (with the valid ones), too many positional values, a field given twice."""
    unknown = sorted(set(kwargs) - set(_FIELDS))
    if unknown:
        close = [m for u in unknown for m in difflib.get_close_matches(u, _FIELDS, 1)]
        hint = f" (did you mean {', '.join(map(repr, close))}?)" if close else ""
        raise ParameterError(
            f"ControllerConfig: unknown keys {unknown}{hint}; valid keys: {list(_FIELDS)}"
        )
    if len(args) > len(_FIELDS):
        raise ParameterError(
            f"ControllerConfig takes at most {len(_FIELDS)} positional values ({', '.join(_FIELDS)}"
            f"), got {len(args)}; give the parameters by name, e.g. ControllerConfig(d1=0.05)"
        )
    for name in _FIELDS[: len(args)]:
        if name in kwargs:
            raise ParameterError(
                f"ControllerConfig: {name} is given twice, by position and by name; give it once"
            )


def _checked_init(init: Callable[..., None]) -> Callable[..., None]:
    @functools.wraps(init)
    def __init__(self: ControllerConfig, *args: Any, **kwargs: Any) -> None:
        check_config_keys(args, kwargs)
        init(self, *args, **kwargs)

    return __init__


# The dataclass's own __init__ (its signature kept), with the keys checked first.
setattr(ControllerConfig, "__init__", _checked_init(ControllerConfig.__init__))  # noqa: B010


def check_pairs(value: object, key: str) -> tuple[tuple[str, str], ...]:
    """``value`` as a tuple of (name, name) pairs of two different non-empty link names;
    raises :class:`ParameterError` naming ``key`` otherwise."""
    expected = f"{key} must be a list of [link, link] pairs of two different link names"
    if isinstance(value, str) or not isinstance(value, list | tuple):
        raise ParameterError(f"{expected}, got {value!r}")
    out = []
    for i, pair in enumerate(value):
        if (
            isinstance(pair, str)
            or not isinstance(pair, list | tuple)
            or len(pair) != 2
            or not all(isinstance(name, str) and name for name in pair)
        ):
            raise ParameterError(f"{expected}; {key}[{i}] = {pair!r}")
        if pair[0] == pair[1]:
            raise ParameterError(f"{expected}; {key}[{i}] pairs {pair[0]!r} with itself")
        out.append((str(pair[0]), str(pair[1])))
    return tuple(out)


class NoRedundancyWarning(UserWarning):
    """The task takes every degree of freedom: avoiding means leaving the task."""


def check_redundancy(
    n: int, config: ControllerConfig, joints: Sequence[str], scenario: str | None = None
) -> None:
    """The arm's redundancy for the task, judged in one place.

    A task the arm cannot track at all (n < m) is refused.  With n == m nothing is left for
    avoidance: every escape costs tracking.  A component (``scenario`` None: a user's own loop,
    which may also use the controller for tracking alone) is warned; a scenario, whose job is
    avoidance, is refused (named ``scenario``).
    """
    m = config.m_task
    if scenario is not None and n <= m:
        task = "position and orientation task (m = 6)" if m == 6 else "position task (m = 3)"
        fix = "turn orientation off, or use" if m == 6 else "use"
        raise NeuroavoidError(
            f"scenario {scenario!r}: the arm has {n} joints {list(joints)} for "
            f"a {task}: no redundancy is left to avoid obstacles with (problem (8) needs more "
            f"joints than m); {fix} an arm with more than {m} joints"
        )
    task = "position and orientation (m = 6)" if config.orientation else "position (m = 3)"
    if n < m:
        raise ParameterError(
            f"the arm has {n} joints {list(joints)} but the task is {task}: it cannot be "
            "tracked; use a position-only task (orientation = false) or an arm with more joints"
        )
    if n == m and config.method != "none":
        warnings.warn(
            f"the arm has {n} joints and the task is {task}: no redundancy is left, so the "
            "controller can avoid an obstacle only by leaving the task (those ticks are reported "
            "infeasible); use a position-only task to keep redundancy",
            NoRedundancyWarning,
            stacklevel=3,
        )

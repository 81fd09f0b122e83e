"""The efficiency controller (paper Section II, "Motion Control"): the long-term, global controller for the robot's
efficiency. It turns the planner's robot actions into joint velocity references ``u_ref``; a safety controller (not
here) may then modify them.

Three parts:

* :func:`solve_ik`: damped-least-squares inverse kinematics for a position goal of a point fixed on link 6 (the
  tool centre point), with a soft "tool axis pointing down" term, within the joint limits. Unreachable goals are
  reported (``IKResult.success`` False, or :class:`~workmate.errors.ConfigError` from ``IKResult.require``).
* :class:`JointMotion`: a straight line in joint space, time-parameterized with a synchronized trapezoidal speed
  profile within per-joint speed and acceleration bounds; it may start with a non-zero path speed (re-timing).
* :class:`EfficiencyController`: actions as small state machines of phases (``deliver``: (tuck, if it starts away
  from rest), approach, descend, grasp, lift, tuck (through the rest configuration, see
  :meth:`EfficiencyController._tuck`), transport, then either wait for the person to take the tool and release
  (``handover="hand"``) or set it down at the handover point, release and lift (``handover="place"``), return;
  ``put back``: tuck, approach, descend, release, lift, return; ``wait``: hold). It follows the planned motion
  with a small feedback term and re-plans from the current ``q`` (keeping the current path speed) whenever the
  tracking error grows, e.g. because a safety controller slowed the robot down, so the reference never jumps
  ahead of the robot.

Frames and units: world frame of the scene, m, rad, s. The flange's x axis is the tool axis (see
:mod:`workmate.control.robot`); "pointing down" means flange x = world -z.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from workmate.control.phases import Phase
from workmate.control.robot import N_JOINTS, RobotModel
from workmate.errors import ConfigError
from workmate.scene.model import Scene
from workmate.task.model import RobotAction

FloatArray = NDArray[np.float64]

#: World direction the tool axis points in for grasping and handing over.
DOWN = np.array([0.0, 0.0, -1.0])

#: Robot action motions the controller knows, with the action kind they start.
DELIVER_MOTIONS = ("delivering",)
PUT_BACK_MOTIONS = ("putting_back", "returning")
WAIT_MOTIONS = ("waiting",)


# -- inverse kinematics --------------------------------------------------------------------------------------


@dataclass(frozen=True)
class IKResult:
    """The answer of :func:`solve_ik`.

    Attributes:
        q: best joint angles found, rad, shape (6,), within the joint limits (even on failure).
        success: whether the point is within ``tol`` of the goal.
        position_error: distance from the tool point to the goal, m.
        orientation_error: angle between the tool axis and the wanted direction, rad (0 if none was asked for).
        iterations: iterations used, over all restarts.
    """

    q: FloatArray
    success: bool
    position_error: float
    orientation_error: float
    iterations: int
    goal: FloatArray

    def require(self) -> FloatArray:
        """``q`` if the goal was reached, else a ConfigError saying how far off it stayed."""
        if not self.success:
            raise ConfigError(
                f"IK: goal {np.round(self.goal, 4).tolist()} m is out of reach: best tool point stays "
                f"{self.position_error * 1000:.1f} mm away (allowed: reachable goals within the joint limits)"
            )
        return self.q


def _angular_jacobian(model: RobotModel, q: FloatArray) -> FloatArray:
    """Angular-velocity Jacobian of link 6 in the world, shape (3, 6): column j is ``s_j z_{j-1}``."""
    T_dh = model.dh_frames(q)
    return np.asarray((T_dh[:N_JOINTS, :3, 2] * model.joint_sign[:, None]).T, dtype=np.float64)


def _tool_state(model: RobotModel, q: FloatArray, tool_point: FloatArray) -> tuple[FloatArray, FloatArray]:
    T = model.flange(q)
    # p_world_tool = R p_flange_tool + t
    return T[:3, :3] @ tool_point + T[:3, 3], T[:3, 0]


def _dls(
    model: RobotModel,
    p_goal: FloatArray,
    q0: FloatArray,
    tool_point: FloatArray,
    direction: FloatArray | None,
    *,
    tol: float,
    max_iter: int,
    damping: float,
    w_orient: float,
    lo: FloatArray,
    hi: FloatArray,
) -> tuple[FloatArray, int]:
    q = q0.copy()
    for it in range(1, max_iter + 1):
        p, axis = _tool_state(model, q, tool_point)
        e_p = p_goal - p
        J = model.jacobian(q, N_JOINTS, tool_point)
        e = e_p
        if direction is not None:
            # e_o = a x d: the angular velocity that turns the tool axis a towards d
            e_o = np.cross(axis, direction)
            if float(np.linalg.norm(e_p)) < tol and float(np.linalg.norm(e_o)) < 1e-6:
                return q, it
            J = np.vstack([J, w_orient * _angular_jacobian(model, q)])
            e = np.concatenate([e_p, w_orient * e_o])
        elif float(np.linalg.norm(e_p)) < tol:
            return q, it
        # dq = J^T (J J^T + lambda^2 I)^-1 e
        dq = J.T @ np.linalg.solve(J @ J.T + damping**2 * np.eye(J.shape[0]), e)
        step = float(np.max(np.abs(dq)))
        if step > 0.3:
            dq *= 0.3 / step
        q = np.clip(q + dq, lo, hi)
    return q, max_iter


def solve_ik(
    model: RobotModel,
    p_goal: ArrayLike,
    q_seed: ArrayLike,
    *,
    tool_point: ArrayLike = (0.0, 0.0, 0.0),
    direction: ArrayLike | None = (0.0, 0.0, -1.0),
    tol: float = 1e-4,
    max_iter: int = 150,
    restarts: int = 8,
    damping: float = 0.02,
    w_orient: float = 0.3,
    seed: int = 0,
) -> IKResult:
    """Joint angles that put a point fixed on link 6 at ``p_goal`` (world, m), the tool axis along ``direction``.

    Damped least squares on the positional Jacobian, stacked with ``w_orient`` (m/rad) times the angular Jacobian
    for the soft orientation term (the error ``a x d`` between tool axis ``a`` and ``direction`` ``d``; rotation
    about the tool axis stays free). Joint angles are clipped into the limits after every step. If the position is
    not reached with the orientation term, it is retried without it ("pointing down where that is sensible").
    Starts from ``q_seed``, then from ``restarts`` random configurations (seeded by ``seed``).

    Args:
        tool_point: the point in the flange frame, m (flange x is the tool axis).
        direction: wanted tool-axis direction in the world (normalized here), or None for position only.
        tol: position tolerance, m.
        damping: DLS damping lambda, m: keeps steps bounded near singularities.
    """
    p = np.asarray(p_goal, dtype=np.float64).reshape(3)
    tp = np.asarray(tool_point, dtype=np.float64).reshape(3)
    q_start = np.asarray(q_seed, dtype=np.float64).reshape(N_JOINTS)
    d: FloatArray | None = None
    if direction is not None:
        d = np.asarray(direction, dtype=np.float64).reshape(3)
        n = float(np.linalg.norm(d))
        if not n > 0:
            raise ConfigError(f"IK: direction must be a non-zero vector, got {d.tolist()}")
        d = d / n
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q_start))):
        raise ConfigError(f"IK: goal and seed must be finite, got {p.tolist()}, {q_start.tolist()}")
    lim = model.limits
    lo, hi = lim.q_min + 1e-6, lim.q_max - 1e-6
    rng = np.random.default_rng(seed)
    seeds = [np.clip(q_start, lo, hi)] + [rng.uniform(lim.q_min, lim.q_max) for _ in range(restarts)]
    kw = {"tol": tol, "max_iter": max_iter, "damping": damping, "w_orient": w_orient, "lo": lo, "hi": hi}
    best: tuple[float, float, FloatArray] | None = None
    total = 0
    for q0 in seeds:
        for dirn in (d, None) if d is not None else (None,):
            q, it = _dls(model, p, q0, tp, dirn, **kw)  # type: ignore[arg-type]
            total += it
            pos, axis = _tool_state(model, q, tp)
            err = float(np.linalg.norm(pos - p))
            ang = 0.0 if d is None else float(np.arccos(np.clip(axis @ d, -1.0, 1.0)))
            # rank: reached first, then orientation error, then position error
            key = (0.0 if err < tol else 1.0 + err, ang)
            if best is None or key < (0.0 if best[0] < tol else 1.0 + best[0], best[1]):
                best = (err, ang, q)
            if err < tol:
                break
            q0 = q
        if best is not None and best[0] < tol and best[1] < 1e-3:
            break
    assert best is not None
    err, ang, q = best
    return IKResult(q=q, success=err < tol, position_error=err, orientation_error=ang, iterations=total, goal=p)


# -- time-parameterized joint motion ---------------------------------------------------------------------------


@dataclass(frozen=True)
class _Trapezoid:
    """Path parameter s(t) from (0, v0) to (1, 0): accelerate at ``a1`` to ``vp``, cruise, decelerate at ``a3``."""

    v0: float
    vp: float
    a1: float
    a3: float
    t1: float
    t2: float
    duration: float

    @staticmethod
    def plan(V: float, A: float, v0: float = 0.0) -> _Trapezoid:
        """Fastest profile with |sd| <= V, |sdd| <= A (except when v0 forces a harder stop), s from 0 to 1."""
        v0 = min(max(v0, 0.0), V)
        if v0 > 0.0 and v0**2 / (2.0 * A) >= 1.0:
            # already too fast to stop within the path at A: stop on it at a = v0^2 / 2
            a3 = v0**2 / 2.0
            return _Trapezoid(v0, v0, 0.0, a3, 0.0, 0.0, v0 / a3)
        d1 = (V**2 - v0**2) / (2.0 * A)
        d3 = V**2 / (2.0 * A)
        if d1 + d3 <= 1.0:
            vp = V
        else:
            # (vp^2 - v0^2) / 2A + vp^2 / 2A = 1
            vp = math.sqrt((2.0 * A + v0**2) / 2.0)
        t1 = (vp - v0) / A
        s1 = (vp**2 - v0**2) / (2.0 * A)
        s3 = vp**2 / (2.0 * A)
        t2 = t1 + max(1.0 - s1 - s3, 0.0) / vp
        return _Trapezoid(v0, vp, A, A, t1, t2, t2 + vp / A)

    def s(self, t: float) -> tuple[float, float, float]:
        """(s, sd, sdd) at time t (clamped to [0, duration])."""
        t = min(max(t, 0.0), self.duration)
        if t < self.t1:
            return self.v0 * t + 0.5 * self.a1 * t * t, self.v0 + self.a1 * t, self.a1
        s1 = self.v0 * self.t1 + 0.5 * self.a1 * self.t1**2
        if t < self.t2:
            return s1 + self.vp * (t - self.t1), self.vp, 0.0
        s2 = s1 + self.vp * (self.t2 - self.t1)
        tau = t - self.t2
        if t >= self.duration:
            return 1.0, 0.0, 0.0
        return min(s2 + self.vp * tau - 0.5 * self.a3 * tau * tau, 1.0), self.vp - self.a3 * tau, -self.a3


@dataclass(frozen=True, eq=False)
class JointMotion:
    """A synchronized straight-line joint motion ``q(t) = q_start + s(t) (q_goal - q_start)``.

    ``s`` follows a trapezoidal speed profile, the fastest one with every joint within ``qd_max`` and ``qdd_max``;
    all joints start and stop together. Build with :meth:`plan`.
    """

    q_start: FloatArray
    q_goal: FloatArray
    profile: _Trapezoid

    @staticmethod
    def plan(
        q_start: ArrayLike,
        q_goal: ArrayLike,
        qd_max: ArrayLike,
        qdd_max: ArrayLike,
        *,
        qd_start: ArrayLike | None = None,
    ) -> JointMotion:
        """Plan from ``q_start`` to ``q_goal`` (rad) within ``qd_max`` (rad/s) and ``qdd_max`` (rad/s^2).

        ``qd_start`` (rad/s): the current joint velocity; its component along the line (non-negative, capped)
        is the starting path speed, so that re-planning a moving robot does not jump to rest.
        """
        q0 = np.array(q_start, dtype=np.float64).reshape(N_JOINTS)
        q1 = np.array(q_goal, dtype=np.float64).reshape(N_JOINTS)
        vmax = np.asarray(qd_max, dtype=np.float64).reshape(N_JOINTS)
        amax = np.asarray(qdd_max, dtype=np.float64).reshape(N_JOINTS)
        if not (np.all(vmax > 0) and np.all(amax > 0)):
            raise ConfigError(f"JointMotion: qd_max and qdd_max must be > 0, got {vmax.tolist()}, {amax.tolist()}")
        D = q1 - q0
        absD = np.abs(D)
        if float(np.max(absD)) < 1e-12:
            return JointMotion(q0, q1, _Trapezoid(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
        moving = absD > 1e-12
        # |D_i| sd <= qd_max_i, |D_i| sdd <= qdd_max_i
        V = float(np.min(vmax[moving] / absD[moving]))
        A = float(np.min(amax[moving] / absD[moving]))
        v0 = 0.0
        if qd_start is not None:
            qd = np.asarray(qd_start, dtype=np.float64).reshape(N_JOINTS)
            v0 = float(qd @ D / (D @ D))
        return JointMotion(q0, q1, _Trapezoid.plan(V, A, v0))

    @property
    def duration(self) -> float:
        """Duration of the motion, s."""
        return self.profile.duration

    def progress(self, t: float) -> float:
        """The path parameter s(t) in [0, 1]."""
        if self.profile.duration == 0.0:
            return 1.0
        return self.profile.s(t)[0]

    def position(self, t: float) -> FloatArray:
        """Joint angles at time t (s since the start), rad; clamped to the ends outside [0, duration]."""
        return self.q_start + self.progress(t) * (self.q_goal - self.q_start)

    def velocity(self, t: float) -> FloatArray:
        """Joint velocities at time t, rad/s (zero outside [0, duration])."""
        if self.profile.duration == 0.0 or t >= self.profile.duration or t < 0.0:
            return np.zeros(N_JOINTS)
        return self.profile.s(t)[1] * (self.q_goal - self.q_start)

    def acceleration(self, t: float) -> FloatArray:
        """Joint accelerations at time t, rad/s^2 (piecewise constant)."""
        if self.profile.duration == 0.0 or t >= self.profile.duration or t < 0.0:
            return np.zeros(N_JOINTS)
        return self.profile.s(t)[2] * (self.q_goal - self.q_start)


# -- the efficiency controller ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class EfficiencyConfig:
    """Settings of :class:`EfficiencyController` (m, rad, s).

    Attributes:
        tool_point: the tool centre point (between the gripper fingers) in the flange frame, m. Default 0.12 m
            along the tool axis: a typical parallel gripper's length (ASSUMED; the paper gives no gripper).
        approach_height: how far above a tool (or its place) the grasp is approached from, m.
        handover_offset: the TCP goal at the handover point, relative to it (world, m).
        handover: ``"hand"``: the robot holds the tool at the handover point until :meth:`handed_over` (a
            hand-to-hand transfer); ``"place"``: it sets the tool down there (from ``approach_height`` above),
            releases it and withdraws, and the person takes it afterwards, so no hand ever meets the gripper.
        rest_point: the TCP at rest, relative to the robot base (world axes), m: over the robot's side of the
            table, 0.45 m above it, out of the worker's working area.
        q_rest: rest configuration (rad); None solves ``rest_point`` by IK.
        speed_fraction: plans use this fraction of ``qd_cap`` so that the feedback term has headroom within it.
        accel_fraction: fraction of ``qdd_max`` the plans use.
        k_feedback: proportional gain on the tracking error, 1/s.
        replan_error: re-plan from the current q when the tracking error exceeds this (max over joints), rad.
        goal_tolerance: a motion is finished when every joint is within this of its goal, rad (1e-3 rad is under
            1 mm at the TCP for the LR Mate's 0.9 m reach).
        grasp_time, release_time: gripper closing and opening, s (ASSUMED, a typical electric gripper).
        wait_time: how long a ``waiting`` action holds, s.
    """

    tool_point: tuple[float, float, float] = (0.12, 0.0, 0.0)
    approach_height: float = 0.10
    handover_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    handover: Literal["hand", "place"] = "hand"
    rest_point: tuple[float, float, float] = (0.0, -0.05, 0.45)
    q_rest: tuple[float, ...] | None = None
    speed_fraction: float = 0.9
    accel_fraction: float = 0.9
    k_feedback: float = 3.0
    replan_error: float = 0.02
    goal_tolerance: float = 1e-3
    grasp_time: float = 0.5
    release_time: float = 0.5
    wait_time: float = 1.0

    def __post_init__(self) -> None:
        for name in ("speed_fraction", "accel_fraction"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise ConfigError(f"EfficiencyConfig.{name} must be in (0, 1], got {v}")
        for name in ("approach_height", "k_feedback", "replan_error", "goal_tolerance"):
            if not getattr(self, name) > 0.0:
                raise ConfigError(f"EfficiencyConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("grasp_time", "release_time", "wait_time"):
            if not getattr(self, name) >= 0.0:
                raise ConfigError(f"EfficiencyConfig.{name} must be >= 0, got {getattr(self, name)}")
        if self.handover not in ("hand", "place"):
            raise ConfigError(f"EfficiencyConfig.handover: {self.handover!r} given; allowed: 'hand', 'place'")
        if self.q_rest is not None and len(self.q_rest) != N_JOINTS:
            raise ConfigError(f"EfficiencyConfig.q_rest needs {N_JOINTS} angles, got {self.q_rest!r}")


class EfficiencyCommand:
    """One step's output: ``u_ref`` (rad/s, shape (6,)), the :class:`Phase`, ``progress`` in [0, 1] through the
    action, ``done``, and ``gripper_closed``."""

    __slots__ = ("u_ref", "phase", "progress", "done", "gripper_closed")

    def __init__(self, u_ref: FloatArray, phase: Phase, progress: float, done: bool, gripper_closed: bool) -> None:
        self.u_ref = u_ref
        self.phase = phase
        self.progress = progress
        self.done = done
        self.gripper_closed = gripper_closed

    def __repr__(self) -> str:
        return f"EfficiencyCommand(phase={self.phase.value!r}, progress={self.progress:.3f}, done={self.done})"


@dataclass
class _Phase:
    """A phase: a motion to ``q_goal`` (if given), else a hold for ``hold`` s (None: until an event)."""

    name: Phase
    q_goal: FloatArray | None = None
    hold: float | None = 0.0
    gripper_closed: bool = False
    target: FloatArray | None = None  # the TCP goal, world, m (for reports and tests)


@dataclass
class _Running:
    action: RobotAction | None
    phases: list[_Phase]
    index: int = 0
    motion: JointMotion | None = None
    t0: float = 0.0
    handed_over: bool = False
    q_prev: FloatArray | None = None
    t_prev: float | None = None
    phase_log: list[Phase] = field(default_factory=list)


class EfficiencyController:
    """Turns robot actions into joint velocity references, phase by phase (see the module docstring).

    Usage: ``start(action, q)`` then, each control step, ``step(q, t, dt)``; call ``handed_over()`` (or pass
    ``handover_done``, a callable polled during the wait) when the person has taken the tool.
    """

    def __init__(
        self,
        model: RobotModel,
        scene: Scene,
        config: EfficiencyConfig | None = None,
        *,
        handover_done: Callable[[], bool] | None = None,
    ) -> None:
        self.model = model
        self.scene = scene
        self.config = config or EfficiencyConfig()
        self.handover_done = handover_done
        if float(np.linalg.norm(model.base[:3, 3] - scene.robot_base)) > 1e-3:
            raise ConfigError(
                f"EfficiencyController: model base at {model.base[:3, 3].tolist()} but the scene's robot base is "
                f"{scene.robot_base.tolist()}; build the model with lr_mate_200id7l(base=...) at the scene's base"
            )
        c = self.config
        self.tool_point = np.array(c.tool_point, dtype=np.float64)
        self.qd_plan = model.qd_cap * c.speed_fraction
        self.qdd_plan = model.limits.qdd_max * c.accel_fraction
        if c.q_rest is not None:
            self.q_rest = np.array(c.q_rest, dtype=np.float64)
            if not model.limits.within(self.q_rest):
                raise ConfigError(f"EfficiencyConfig.q_rest {list(c.q_rest)} is outside the joint limits")
        else:
            seed = np.array([-np.pi / 2, 0.0, 0.0, 0.0, -np.pi / 2, 0.0])
            p_rest = scene.robot_base + np.array(c.rest_point)
            self.q_rest = self.ik(p_rest, seed, "rest_point").q
        self._run: _Running | None = None

    # -- helpers --------------------------------------------------------------------------------------------

    def tcp(self, q: ArrayLike) -> FloatArray:
        """World position of the tool centre point, m."""
        return np.asarray(self.model.points(q, N_JOINTS, self.tool_point), dtype=np.float64)

    def ik(self, p_goal: ArrayLike, q_seed: ArrayLike, what: str = "goal") -> IKResult:
        """IK for the TCP at ``p_goal`` pointing down; ConfigError naming ``what`` if out of reach."""
        res = solve_ik(self.model, p_goal, q_seed, tool_point=self.tool_point, direction=DOWN)
        if not res.success:
            raise ConfigError(
                f"EfficiencyController: {what} {np.round(res.goal, 4).tolist()} m is out of the robot's reach "
                f"(best TCP {res.position_error * 1000:.1f} mm away)"
            )
        return res

    def _tuck(self, closed: bool) -> _Phase:
        """Through the rest configuration: the tools and the handover point lie on either side of the base, and
        a straight joint-space line between them swings the stretched arm past the front of the base, toward the
        person; tucked at rest, the arm turns over its own side of the table instead."""
        return _Phase(Phase.TUCK, self.q_rest.copy(), gripper_closed=closed, target=self.tcp(self.q_rest))

    def _plan_phases(self, action: RobotAction, q: FloatArray) -> list[_Phase]:
        c = self.config
        up = np.array([0.0, 0.0, c.approach_height])
        if action.motion in WAIT_MOTIONS:
            return [_Phase(Phase.HOLD, hold=c.wait_time)]
        if action.object not in self.scene.objects:
            raise ConfigError(
                f"EfficiencyController: action {action.name!r} names object {action.object!r}, which the scene "
                f"{self.scene.name!r} does not place; it places: {', '.join(self.scene.objects)}"
            )
        p_tool = self.scene.objects[action.object].position
        if action.motion in DELIVER_MOTIONS:
            q_above = self.ik(p_tool + up, self.q_rest, f"above {action.object}").q
            q_grasp = self.ik(p_tool, q_above, f"grasp of {action.object}").q
            p_hand = self.scene.handover + np.array(c.handover_offset)
            # started away from rest (the robot was turned to another tool): tuck first, as between the areas
            lead = [self._tuck(closed=False)] if float(np.max(np.abs(q - self.q_rest))) > 1e-3 else []
            fetch = [
                *lead,
                _Phase(Phase.APPROACH, q_above, target=p_tool + up),
                _Phase(Phase.DESCEND, q_grasp, target=p_tool.copy()),
                _Phase(Phase.GRASP, hold=c.grasp_time, gripper_closed=True),
                _Phase(Phase.LIFT, q_above, gripper_closed=True, target=p_tool + up),
                self._tuck(closed=True),
            ]
            back = _Phase(Phase.RETURN, self.q_rest.copy(), target=self.tcp(self.q_rest))
            if c.handover == "place":
                q_over = self.ik(p_hand + up, q_above, "above the handover point").q
                q_set = self.ik(p_hand, q_over, "handover point").q
                return [
                    *fetch,
                    _Phase(Phase.TRANSPORT, q_over, gripper_closed=True, target=p_hand + up),
                    _Phase(Phase.SET_DOWN, q_set, gripper_closed=True, target=p_hand.copy()),
                    _Phase(Phase.RELEASE, hold=c.release_time),
                    _Phase(Phase.WITHDRAW, q_over, target=p_hand + up),
                    back,
                ]
            q_hand = self.ik(p_hand, q_above, "handover point").q
            return [
                *fetch,
                _Phase(Phase.TRANSPORT, q_hand, gripper_closed=True, target=p_hand),
                _Phase(Phase.WAIT_HANDOVER, hold=None, gripper_closed=True),
                _Phase(Phase.RELEASE, hold=c.release_time),
                back,
            ]
        if action.motion in PUT_BACK_MOTIONS:
            q_above = self.ik(p_tool + up, q, f"above the place of {action.object}").q
            q_place = self.ik(p_tool, q_above, f"place of {action.object}").q
            return [
                self._tuck(closed=True),
                _Phase(Phase.APPROACH, q_above, gripper_closed=True, target=p_tool + up),
                _Phase(Phase.DESCEND, q_place, gripper_closed=True, target=p_tool.copy()),
                _Phase(Phase.RELEASE, hold=c.release_time),
                _Phase(Phase.LIFT, q_above, target=p_tool + up),
                _Phase(Phase.RETURN, self.q_rest.copy(), target=self.tcp(self.q_rest)),
            ]
        raise ConfigError(
            f"EfficiencyController: action {action.name!r} has motion {action.motion!r}; allowed: "
            f"{', '.join(DELIVER_MOTIONS + PUT_BACK_MOTIONS + WAIT_MOTIONS)}"
        )

    # -- public API -----------------------------------------------------------------------------------------

    def start(self, action: RobotAction, q: ArrayLike | None = None) -> None:
        """Begin ``action`` from joint angles ``q`` (rad; the rest configuration if None).

        Every goal is solved by IK here, so an unreachable goal raises ConfigError before the robot moves.
        """
        q_ = self.q_rest.copy() if q is None else np.asarray(q, dtype=np.float64).reshape(N_JOINTS)
        self._run = _Running(action, self._plan_phases(action, q_))

    def wait(self, duration: float | None = None) -> None:
        """Hold the current configuration for ``duration`` s (``wait_time`` if None)."""
        hold = self.config.wait_time if duration is None else float(duration)
        self._run = _Running(None, [_Phase(Phase.HOLD, hold=hold)])

    def rest(self) -> None:
        """Go straight back to the rest configuration, e.g. when an action is dropped before its tool was
        grasped (the robot is then on its side of the table, between rest and the tool area)."""
        self._run = _Running(None, [_Phase(Phase.RETURN, self.q_rest.copy(), target=self.tcp(self.q_rest))])

    def handed_over(self) -> None:
        """The person has taken the tool: leave ``wait_handover``."""
        if self._run is not None:
            self._run.handed_over = True

    @property
    def phase(self) -> Phase:
        """The current phase (``IDLE`` when there is no action, ``DONE`` at its end)."""
        run = self._run
        if run is None:
            return Phase.IDLE
        return run.phases[run.index].name if run.index < len(run.phases) else Phase.DONE

    @property
    def tool_released(self) -> bool:
        """Whether the current delivery has let go of its tool at the handover point (the release is over)."""
        run = self._run
        if run is None or run.action is None or run.action.motion not in DELIVER_MOTIONS:
            return False
        names = [ph.name for ph in run.phases]
        return Phase.RELEASE in names and run.index > names.index(Phase.RELEASE)

    @property
    def holding(self) -> bool:
        """Whether the gripper holds a tool now (the current phase has it closed)."""
        run = self._run
        return run is not None and run.index < len(run.phases) and run.phases[run.index].gripper_closed

    @property
    def phase_log(self) -> tuple[Phase, ...]:
        """Phases entered so far in the current action, in order."""
        return tuple(self._run.phase_log) if self._run is not None else ()

    def phase_target(self, name: str) -> FloatArray | None:
        """The TCP goal (world, m) of the current action's phase ``name``, if it is a motion."""
        if self._run is None:
            return None
        for ph in self._run.phases:
            if ph.name == name and ph.target is not None:
                return ph.target.copy()
        return None

    def step(self, q: ArrayLike, t: float, dt: float) -> EfficiencyCommand:
        """The joint velocity reference for the step from time ``t`` (s) to ``t + dt``, given the measured ``q``.

        ``u_ref = (q_plan(tau + dt) - q_plan(tau)) / dt + k (q_plan(tau) - q)``, clipped to ``qd_cap`` keeping
        its direction. If ``|q_plan - q|`` exceeds ``replan_error`` (the robot was slowed or pushed), the motion is
        re-planned from ``q`` with the robot's measured velocity along the new line.
        """
        q_ = np.asarray(q, dtype=np.float64).reshape(N_JOINTS)
        if dt <= 0:
            raise ConfigError(f"EfficiencyController.step: dt must be > 0, got {dt}")
        run = self._run
        if run is None:
            return EfficiencyCommand(np.zeros(N_JOINTS), Phase.IDLE, 0.0, True, False)
        qd_meas = np.zeros(N_JOINTS)
        if run.q_prev is not None and run.t_prev is not None and t > run.t_prev:
            qd_meas = (q_ - run.q_prev) / (t - run.t_prev)
        run.q_prev, run.t_prev = q_.copy(), t
        u = np.zeros(N_JOINTS)
        n = len(run.phases)
        while run.index < n:
            ph = run.phases[run.index]
            if len(run.phase_log) <= run.index:
                run.phase_log.append(ph.name)
                run.t0 = t
                run.motion = None
                if ph.q_goal is not None:
                    run.motion = JointMotion.plan(q_, ph.q_goal, self.qd_plan, self.qdd_plan, qd_start=qd_meas)
            if ph.q_goal is None:
                # a hold: stay; leave when the time is up or the event has come
                if ph.hold is None:
                    if self.handover_done is not None and self.handover_done():
                        run.handed_over = True
                    finished = run.handed_over
                else:
                    finished = t - run.t0 >= ph.hold - 1e-9
                if not finished:
                    break
                run.index += 1
                continue
            motion = run.motion
            assert motion is not None
            tau = t - run.t0
            if float(np.max(np.abs(motion.position(tau) - q_))) > self.config.replan_error:
                motion = JointMotion.plan(q_, ph.q_goal, self.qd_plan, self.qdd_plan, qd_start=qd_meas)
                run.motion, run.t0, tau = motion, t, 0.0
            err_goal = float(np.max(np.abs(ph.q_goal - q_)))
            if tau >= motion.duration and err_goal < self.config.goal_tolerance:
                run.index += 1
                continue
            # u = (q_plan(tau + dt) - q_plan(tau)) / dt + k (q_plan(tau) - q)
            u = (motion.position(tau + dt) - motion.position(tau)) / dt
            u = u + self.config.k_feedback * (motion.position(tau) - q_)
            break
        u = self.model.clip_velocity(u, preserve_direction=True)
        done = run.index >= n
        frac = 0.0
        if not done:
            ph = run.phases[run.index]
            if ph.q_goal is not None and run.motion is not None:
                frac = run.motion.progress(t - run.t0)
            elif ph.hold:
                frac = min((t - run.t0) / ph.hold, 1.0)
        progress = 1.0 if done else (run.index + frac) / n
        closed = run.phases[run.index].gripper_closed if not done else False
        return EfficiencyCommand(u, self.phase, float(progress), done, closed)

"""The collaborative episode: Algorithm 1 of Cheng et al. (RA-L 2020) in closed loop, in simulated time.

Every control step (the sensor's 30 Hz), :meth:`Episode.step` runs::

    simulated worker (true pose; an optional ``perturb`` hook moves it, e.g. an aggressive reach)
      -> Kinect frames that have *arrived* by now (capture time + latency <= t; noise and drops as sensed)
      -> recognizer (proposed mode)  -> plan belief -> planner (Algorithm 1) -> efficiency controller
      -> predictor (trajectory prediction on)   ------------------------------> safety controller (SSA)
      -> robot (kinematic: q <- q + u dt)

until the person has finished the task and the robot is idle, or ``time_limit`` passes.

Planner modes (the paper's H2 "plan recognition" 0/1/2): ``reactive`` (told each human action once it is
finished), ``oracle`` (the true plan and step) and ``proposed`` (the recognizer's plan estimate). The trajectory
predictor is fed the recognizer's action labels in the proposed mode and the true ones otherwise (the reactive and
oracle robots have no recognizer of their own; DESIGN.md: prediction uses the action labels).

The robot's actions. A planned robot action delivers its tool: fetch it, tuck, carry it to the handover point, set
it down (:class:`~workmate.control.efficiency.EfficiencyConfig` ``handover="place"``), withdraw. The action counts
as done once the tool is down; the person is told the tool is there (:meth:`OnlineWorker.tool_ready`) once the
TCP is ``receive_clearance`` from the handover point, and reaches for it then. When the planner says *recover*
(the buffer's head changed while the robot was busy), a tool in the gripper is put back in its place; an action
dropped before its grasp sends the robot back to rest; then the new action starts. A put-back always finishes
before anything else starts (the gripper holds one tool).

The log (:class:`EpisodeLog`) holds every control step (robot joints and command, safety mode, the true
human-robot distance, the robot's phase), every recognized frame (motion, action, corrected action, plan
posterior), every planner decision that differs from the one before (with its reason) and every event (an action
started, a tool put back, a tool ready). :meth:`Episode.run` with ``mcap=`` also writes it as MCAP
(:mod:`workmate.logs`) as it goes. An exception or Ctrl-C midway leaves both: the MCAP file is closed in a
``finally`` and the in-memory log keeps every completed step (:attr:`Episode.log`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from workmate.control import (
    EfficiencyConfig,
    EfficiencyController,
    SafetyController,
    SafetyParams,
    ToolCapsule,
    lr_mate_200id7l,
    robot_capsules,
)
from workmate.control.geometry import CapsuleArray, capsule_distance_matrix, human_capsule_array
from workmate.control.robot import RobotModel
from workmate.errors import ConfigError
from workmate.perception.frame import PoseFrame
from workmate.planning import Belief, Decision, Planner, PlannerConfig
from workmate.planning.planner import Mode
from workmate.prediction import DEFAULT_ADAPTATION, NetworkPredictor, Prediction
from workmate.prediction.modelfile import default_trajectory_model
from workmate.recognition.motion import default_motion_model
from workmate.recognition.plan_inference import PlanInferenceConfig
from workmate.recognition.recognizer import (
    DEFAULT_REFERENCE_RATE_HZ,
    RecognitionStep,
    Recognizer,
    RecognizerConfig,
)
from workmate.scene import Scene
from workmate.sim import KinectConfig, OnlineWorker
from workmate.sim.trials import calibrated_radius
from workmate.sim.worker import Subject
from workmate.task.model import RobotAction, Task

if TYPE_CHECKING:
    from workmate.logs import EpisodeMcapWriter
    from workmate.prediction.net import TrajectoryModel
    from workmate.recognition.motion import MotionModel

FloatArray = npt.NDArray[np.float64]
#: Plan inference's cost of a frame whose motion matches a reference action but whose object does not (the
#: paper's is 1, as for a frame that matches nothing). In the loop the person often waits, still, for a tool,
#: and a still hand says nothing of which tool; with 1, a long wait on the nearest object's evidence drags the
#: alignment to another plan's step with that object.
PARTIAL_COST = 0.5
#: A tool farther than this (m) from the handover point, after the robot set it down there, has been taken.
TAKEN_AWAY = 0.05
MODES: tuple[str, ...] = ("reactive", "oracle", "proposed")


@dataclass(frozen=True)
class EpisodeConfig:
    """Settings of one :class:`Episode` (SI units).

    ``mode``: the planner's (reactive, oracle, proposed); ``prediction``: trajectory prediction on or off;
    ``threshold``: Algorithm 1's (0.70). ``control_hz``: the loop's rate, the Kinect's 30 Hz.
    ``receive_clearance`` (m): how far the TCP must be from the handover point before the person reaches for a
    tool set down there (ASSUMED: people keep clear of a moving industrial arm). ``stale_after`` (s): a frame older
    than this (by arrival) makes perception stale for the safety controller. ``patience`` (s): how long the
    person waits for a tool before fetching it themselves.
    """

    mode: Mode = "proposed"
    prediction: bool = True
    threshold: float = 0.70
    time_limit: float = 240.0
    control_hz: float = 30.0
    receive_clearance: float = 0.3
    stale_after: float = 0.2
    patience: float = 60.0
    efficiency: EfficiencyConfig = field(default_factory=lambda: EfficiencyConfig(handover="place"))
    safety: SafetyParams = field(default_factory=lambda: SafetyParams(tool=ToolCapsule()))
    kinect: KinectConfig = field(default_factory=KinectConfig)

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"EpisodeConfig.mode: {self.mode!r} given; allowed: {', '.join(MODES)}")
        for name in ("time_limit", "control_hz", "receive_clearance", "stale_after", "patience"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v) or v <= 0:
                raise ConfigError(f"EpisodeConfig.{name}: {v!r} given, a finite number > 0 expected")
        PlannerConfig(self.mode, self.threshold)  # checks the threshold


@dataclass
class EpisodeLog:
    """What happened, step by step (lists grow as the episode runs; times in s, lengths in m, angles in rad).

    Per control step: ``t``, ``q`` (6,), ``u`` (6,) the safe command, ``safety_mode``, ``distance`` (true minimum
    robot-human capsule distance at the step's start), ``phase`` (the efficiency controller's), ``human_action``
    (the true one). Per recognized frame (proposed mode): ``recognition`` rows of (capture time, time it was used
    (its arrival, to the control step), motion, (motion, object), corrected action name, best plan index, plan
    posterior). ``decisions``: each planner decision that
    differs from the previous one. ``events``: (t, text).
    """

    plans: tuple[str, ...]
    t: list[float] = field(default_factory=list)
    q: list[FloatArray] = field(default_factory=list)
    u: list[FloatArray] = field(default_factory=list)
    safety_mode: list[str] = field(default_factory=list)
    distance: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    human_action: list[str] = field(default_factory=list)
    recognition: list[tuple[float, float, str, tuple[str, str], str, int, FloatArray]] = field(default_factory=list)
    decisions: list[Decision] = field(default_factory=list)
    events: list[tuple[float, str]] = field(default_factory=list)

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready copy (lists of numbers and strings)."""
        return {
            "plans": list(self.plans),
            "t": self.t,
            "q": [x.tolist() for x in self.q],
            "u": [x.tolist() for x in self.u],
            "safety_mode": self.safety_mode,
            "distance": self.distance,
            "phase": self.phase,
            "human_action": self.human_action,
            "recognition": [
                {
                    "t": t,
                    "used": u,
                    "motion": m,
                    "action": list(a),
                    "corrected": c,
                    "best": b,
                    "posterior": p.tolist(),
                }
                for t, u, m, a, c, b, p in self.recognition
            ],
            "decisions": [
                {"t": d.t, "buffer": list(d.buffer), "execute": d.execute, "recover": d.recover, "reason": d.reason}
                for d in self.decisions
            ],
            "events": [{"t": t, "text": e} for t, e in self.events],
        }


@dataclass(frozen=True)
class Span:
    """One action (a human's or the robot's): ``action`` from ``start`` to ``end`` (s)."""

    action: str
    start: float
    end: float


@dataclass(frozen=True)
class EpisodeMetrics:
    """Outcome of one episode (s, m).

    ``completion_time``: when the person finished the last step (``time_limit`` if not finished). ``collisions``:
    contact onsets (true capsules at distance <= 0). ``waiting_time``: time the person spent waiting for a tool.
    ``mc_accuracy``, ``action_accuracy``, ``corrected_action_accuracy``, ``pr_accuracy``: over the recognized
    frames as in Table I (NaN without a recognizer). ``safety_modified_time``: the safety controller changed the
    command (projected or evading); ``safety_stopped_time``: it slowed or stopped the robot.
    """

    finished: bool
    completion_time: float
    min_distance: float
    collisions: int
    waiting_time: float
    deliveries: int
    recoveries: int
    mc_accuracy: float
    action_accuracy: float
    corrected_action_accuracy: float
    pr_accuracy: float
    safety_modified_time: float
    safety_stopped_time: float


@dataclass(frozen=True)
class EpisodeResult:
    metrics: EpisodeMetrics
    log: EpisodeLog
    human: tuple[Span, ...]
    robot: tuple[Span, ...]


def robot_for(scene: Scene) -> RobotModel:
    """The LR Mate 200iD/7L at the scene's robot base."""
    T = np.eye(4)
    T[:3, 3] = scene.robot_base
    return lr_mate_200id7l(base=T)


#: ``perturb(episode, t, xyz) -> xyz``: moves the true pose at time ``t`` (s) before anything sees it.
Perturb = Callable[["Episode", float, FloatArray], FloatArray]


class Episode:
    """One person (``subject`` doing ``plan``, an index into ``task.plans``) and the robot, in closed loop.

    ``seed`` (ints): the worker's and the sensor's randomness; the same seed gives the same episode, bit for bit.
    ``change_plan``: (time s, plan index) at which the person switches plans. ``radius``: the predictor's
    uncertainty radius (m per horizon step; None: :func:`calibrated_radius`). ``perturb``: see :data:`Perturb`.
    ``motion_model``, ``trajectory_model``: the recognizer's and predictor's networks (None: the shipped desktop
    ones; a task of your own needs its own, see ``workmate train``).
    Use :meth:`run`, or :meth:`step` until it returns False, then :meth:`result`.
    """

    def __init__(
        self,
        task: Task,
        scene: Scene,
        subject: Subject,
        plan: int,
        seed: tuple[int, ...] | list[int] | int,
        config: EpisodeConfig | None = None,
        *,
        change_plan: tuple[float, int] | None = None,
        radius: npt.ArrayLike | None = None,
        perturb: Perturb | None = None,
        model: RobotModel | None = None,
        motion_model: MotionModel | None = None,
        trajectory_model: TrajectoryModel | None = None,
    ) -> None:
        self.config = cfg = config or EpisodeConfig()
        if not 0 <= plan < len(task.plans):
            raise ConfigError(f"Episode: plan {plan} given; the task {task.name!r} has plans 0..{len(task.plans) - 1}")
        if change_plan is not None and not 0 <= change_plan[1] < len(task.plans):
            raise ConfigError(f"Episode: change_plan to plan {change_plan[1]}; allowed 0..{len(task.plans) - 1}")
        self.task, self.scene, self.subject, self.plan = task, scene, subject, plan
        self.model = model if model is not None else robot_for(scene)
        self.worker = OnlineWorker(
            task,
            task.plans[plan],
            scene,
            subject,
            seed,
            kinect=cfg.kinect,
            time_limit=cfg.time_limit,
            patience=cfg.patience,
            change_plan=None if change_plan is None else (change_plan[0], task.plans[change_plan[1]]),
        )
        self.dt = 1.0 / cfg.control_hz
        self.eff = EfficiencyController(self.model, scene, cfg.efficiency)
        self.safety = SafetyController(self.model, cfg.safety)
        self.planner = Planner(task, PlannerConfig(cfg.mode, cfg.threshold))
        self.recognizer: Recognizer | None = None
        if cfg.mode == "proposed":
            self.recognizer = Recognizer(
                task,
                scene.object_positions,
                motion_model if motion_model is not None else default_motion_model(),
                RecognizerConfig(
                    plan=PlanInferenceConfig(reference_rate_hz=DEFAULT_REFERENCE_RATE_HZ, partial_cost=PARTIAL_COST),
                    expected_object_cost=True,
                ),
                handover=scene.handover,
            )
        self.predictor: NetworkPredictor | None = None
        if cfg.prediction:
            r = np.asarray(calibrated_radius() if radius is None else radius, dtype=np.float64)
            net = trajectory_model if trajectory_model is not None else default_trajectory_model()
            self.predictor = NetworkPredictor(net, DEFAULT_ADAPTATION, radius=r)
        self.perturb = perturb
        self._tools = {r.object for r in task.robot_actions.values()}
        joints = self.worker.trial.joints
        self._pj = [joints.index(n) for n in self.predictor.joints] if self.predictor is not None else []
        n_steps = int(math.floor(cfg.time_limit * cfg.control_hz))
        self._seen = np.zeros((n_steps + 1, len(joints), 3))  # the true pose used at each step (= capture)
        self.n_steps = n_steps
        self.t_end = n_steps  # a perturbation may end the episode earlier
        self.k = 0
        self.q = self.eff.q_rest.copy()
        self.log = EpisodeLog(plans=tuple(p.name for p in task.plans))
        self.done: list[str] = []  # robot actions whose tool is down
        self.current: str | None = None  # the delivery under way (tool not down yet)
        self.putting_back: str | None = None  # the tool being put back
        self._pending: str | None = None  # a tool down, the person not told yet
        self._k_frame = -1
        self._estimate: RecognitionStep | None = None
        self._pred: Prediction | None = None
        self._last_decision: Decision | None = None
        self._recoveries = 0
        self._collisions = 0
        self._in_contact = False
        self._spans: list[list[Any]] = []  # robot actions [name, start, end]
        self._mcap: EpisodeMcapWriter | None = None

    # -- the loop -------------------------------------------------------------------------------------------

    @property
    def t(self) -> float:
        return self.k * self.dt

    def idle(self) -> bool:
        return self.current is None and self.putting_back is None and self.eff.phase in ("idle", "done")

    def finished(self) -> bool:
        """The person is done and the robot idle, or the time is up."""
        return self.k > min(self.t_end, self.n_steps) or (self.worker.finished(self.t) and self.idle())

    def step(self) -> bool:
        """One control step; False (and nothing done) once the episode is over."""
        if self.finished():
            return False
        t, k = self.t, self.k
        worker = self.worker
        xyz = worker.trial.xyz[worker.sample(t)]
        if self.perturb is not None:
            xyz = self.perturb(self, t, xyz)
        self._seen[k] = xyz
        humans, stale = self._perceive(t)
        self._plan(t)
        cmd = self.eff.step(self.q, t, self.dt)
        if self.predictor is not None:
            self._pred = self.predictor.predict()
        sc = self.safety.step(self.q, cmd.u_ref, humans, self._pred, t, self.dt, perception_stale=stale)
        if sc.mode in ("slowing", "stopped") and (not self.log.safety_mode or self.log.safety_mode[-1] != sc.mode):
            self._event(t, f"safety: {sc.reason}")  # a fail-safe or protective stop begins
        robot, _ = robot_capsules(self.model, self.q, self.config.safety.tool)
        true_humans = human_capsule_array(worker.trial.joints, xyz)
        d = float(capsule_distance_matrix(robot, true_humans).d.min())
        contact = d <= 0.0
        self._collisions += contact and not self._in_contact
        self._in_contact = contact
        self._bookkeep(t, cmd.done)
        log = self.log
        log.t.append(t)
        log.q.append(self.q.copy())
        log.u.append(sc.u.copy())
        log.safety_mode.append(sc.mode)
        log.distance.append(d)
        log.phase.append(cmd.phase)
        log.human_action.append(str(worker.trial.action[worker.sample(t)]))
        if self._mcap is not None:
            self._write_mcap(t, xyz, robot, sc.min_distance, d)
        self.q = self.q + sc.u * self.dt
        self.k += 1
        return True

    def run(self, mcap: str | Path | None = None) -> EpisodeResult:
        """Run to the end; with ``mcap`` write the MCAP log as it goes (closed even on an exception)."""
        if mcap is not None:
            from workmate.logs import EpisodeMcapWriter

            self._mcap = EpisodeMcapWriter(mcap)
        try:
            while self.step():
                pass
        finally:
            if self._mcap is not None:
                self._mcap.close()
                self._mcap = None
        return self.result()

    # -- pieces ---------------------------------------------------------------------------------------------

    def _perceive(self, t: float) -> tuple[CapsuleArray | None, bool]:
        """Feed the frames that have arrived by ``t`` to the recognizer and predictor; the latest valid frame's
        capsules and whether it is stale."""
        sensed = self.worker.sensed
        k_new = self._k_frame
        while k_new + 1 < len(sensed) and sensed.arrival_t[k_new + 1] <= t + 1e-9:
            k_new += 1
        for kf in range(self._k_frame + 1, k_new + 1):
            if sensed.dropped[kf]:
                continue
            # a frame's sensor error (measured - true) on the pose used at its capture
            xyz = self._seen[self._step_at(sensed.t[kf])] + sensed.xyz[kf] - sensed.true_xyz[kf]
            motion, obj = str(sensed.motion[kf]), str(sensed.object[kf])
            if self.recognizer is not None:
                frame = PoseFrame(t=float(sensed.t[kf]), joints=sensed.joints, xyz=xyz, valid=sensed.valid[kf].copy())
                positions = self._object_positions(kf)
                out = self.recognizer.step(frame, positions)
                if out is not None:
                    self._estimate = out
                    est = out.best
                    motion, obj = est.action
                    ca = est.corrected_action
                    self.log.recognition.append(
                        (float(sensed.t[kf]), t, out.motion, est.action, ca.name, est.plan.best, est.plan.posterior)
                    )
                    if self._mcap is not None:
                        self._mcap.plan_posterior(t, self.log.plans, est.plan.posterior)
            if self.predictor is not None:
                self.predictor.observe(float(sensed.t[kf]), xyz[self._pj], motion, obj)
        self._k_frame = k_new
        k_valid = k_new
        while k_valid >= 0 and sensed.dropped[k_valid]:
            k_valid -= 1
        if k_valid < 0:
            return None, True
        stale = t - float(sensed.arrival_t[k_valid]) > self.config.stale_after
        xyz = self._seen[self._step_at(sensed.t[k_valid])] + sensed.xyz[k_valid] - sensed.true_xyz[k_valid]
        return human_capsule_array(sensed.joints, xyz), stale

    def _step_at(self, t_capture: float) -> int:
        """The control step whose pose a frame captured at ``t_capture`` (s) saw (the sensor and the loop may run
        at different rates)."""
        return min(int(round(float(t_capture) * self.config.control_hz)), self.k)

    def _object_positions(self, kf: int) -> dict[str, FloatArray]:
        """What the perception module reports of the objects at frame ``kf``: the simulator's positions of the
        parts and of every tool the person has taken; a tool not taken yet is where the person will receive it,
        at the handover point (the robot brings it there). Reporting it in the tool area would make the nearest
        tool look like the one a waiting person wants."""
        out = {}
        handover = self.scene.handover
        for o, p in self.worker.sensed.object_positions.items():
            taken = o in self.worker.ready and float(np.linalg.norm(p[kf] - handover)) > TAKEN_AWAY
            out[o] = p[kf] if o not in self._tools or taken else handover
        return out

    def _belief(self, t: float) -> Belief | None:
        mode = self.config.mode
        if mode == "proposed":
            return None if self._estimate is None else Belief.from_estimate(self._estimate.best.plan)
        if mode == "oracle":
            trial = self.worker.trial
            i = self.worker.sample(t)
            plan = (
                trial.plans[-1]
                if trial.switch_step is not None and trial.step[i] >= trial.switch_step
                else trial.plans[0]
            )
            g = next(p.index for p in self.task.plans if p.name == plan.name)
            j = self.task.plans[g].human_actions.index(str(trial.action[i]))  # the person's step in that plan
            return Belief.certain(len(self.task.plans), g, j)
        return None

    def _finished_human(self, t: float) -> tuple[str, ...]:
        trial = self.worker.trial
        n = sum(1 for tm in trial.timings if tm.end <= t)
        return trial.actions_followed[:n]

    def _plan(self, t: float) -> None:
        mode = self.config.mode
        belief = self._belief(t)
        if mode == "proposed" and belief is None:
            return  # nothing recognized yet: wait
        dec = self.planner.step(t, belief, done=self.done, current=self.current, finished_human=self._finished_human(t))
        last = self._last_decision
        if last is None or (last.buffer, last.execute, last.recover) != (dec.buffer, dec.execute, dec.recover):
            self.log.decisions.append(dec)
            if self._mcap is not None:
                self._mcap.event(t, f"buffer [{', '.join(dec.buffer)}] execute {dec.execute}: {dec.reason}")
        self._last_decision = dec
        if self.putting_back is not None:
            return  # the gripper is busy: finish the put-back first
        if dec.recover and self.current is not None:
            self._recoveries += 1
            self._end_span(t)
            obj = self.task.robot_actions[self.current].object
            if self.eff.holding:
                self.eff.start(RobotAction(f"put back {obj}", "putting_back", obj), self.q)
                self.putting_back = obj
                self._event(t, f"recover {self.current}: put {obj} back")
                self.current = None
                return
            self._event(t, f"recover {self.current}: not grasped yet, dropped")
            self.current = None
            if dec.execute is None:
                self.eff.rest()
        if dec.execute is not None and self.current is None and dec.execute not in self.done:
            self.eff.start(self.task.robot_actions[dec.execute], self.q)
            self.current = dec.execute
            self._spans.append([dec.execute, t, math.nan])
            self._event(t, f"start {dec.execute}")

    def _bookkeep(self, t: float, cmd_done: bool) -> None:
        """Tool down -> the action is done; TCP clear -> the person is told; a put-back over -> free."""
        if self.current is not None and self.eff.tool_released:
            self.done.append(self.current)
            self._pending = self.task.robot_actions[self.current].object
            self._event(t, f"{self.current} done: {self._pending} set down")
            self._end_span(t)
            self.current = None
        if self._pending is not None:
            gap = float(np.linalg.norm(self.eff.tcp(self.q) - self.scene.handover))
            if gap > self.config.receive_clearance:
                self.worker.tool_ready(self._pending, t)
                self._event(t, f"{self._pending} ready for the person")
                self._pending = None
        if self.putting_back is not None and cmd_done:
            self._event(t, f"{self.putting_back} put back")
            self.putting_back = None

    def _end_span(self, t: float) -> None:
        if self._spans and math.isnan(self._spans[-1][2]):
            self._spans[-1][2] = t

    def _event(self, t: float, text: str) -> None:
        self.log.events.append((t, text))
        if self._mcap is not None:
            self._mcap.event(t, text, topic="/episode/events")

    def _write_mcap(self, t: float, xyz: FloatArray, robot: CapsuleArray, d_seen: float, d_true: float) -> None:
        w = self._mcap
        assert w is not None
        w.joint_state(t, [f"joint_{i + 1}" for i in range(6)], self.q)
        T = self.model.fk(self.q)
        w.transforms(t, [("world", f"link_{i}", T[i]) for i in range(T.shape[0])])
        w.skeleton(t, self.worker.trial.joints, xyz)
        w.capsules(t, robot.p, robot.q, robot.radius, "robot")
        w.scalar(t, "/safety/min_distance", d_true)
        if math.isfinite(d_seen):
            w.scalar(t, "/safety/sensed_min_distance", d_seen)

    # -- the outcome ----------------------------------------------------------------------------------------

    def result(self) -> EpisodeResult:
        trial, log = self.worker.trial, self.log
        finished = self.worker.finished(self.t)
        t_done = trial.duration if finished else self.config.time_limit
        waiting = float(np.count_nonzero(trial.waiting[trial.t <= t_done])) / trial.rate_hz
        modes = np.array(log.safety_mode)
        mc = act = corr = pr = math.nan
        if log.recognition:
            sensed = self.worker.sensed
            lib = self.task.library
            idx = np.clip(np.searchsorted(sensed.t, [r[0] for r in log.recognition]), 0, len(sensed) - 1)
            followed = trial.actions_followed
            hits = np.zeros(4)
            for (_, _, motion, action, corrected, best, _), kf in zip(log.recognition, idx, strict=True):
                true_m, true_o, true_a = str(sensed.motion[kf]), str(sensed.object[kf]), str(sensed.action[kf])
                hits += (
                    motion == true_m,
                    tuple(action) == (true_m, true_o),
                    corrected == true_a,
                    best in lib.consistent_plans(followed[: int(sensed.step[kf]) + 1]),
                )
            mc, act, corr, pr = (float(x) for x in hits / len(log.recognition))
        metrics = EpisodeMetrics(
            finished=finished,
            completion_time=t_done,
            min_distance=float(min(log.distance)) if log.distance else math.inf,
            collisions=self._collisions,
            waiting_time=waiting,
            deliveries=len(self.done),
            recoveries=self._recoveries,
            mc_accuracy=mc,
            action_accuracy=act,
            corrected_action_accuracy=corr,
            pr_accuracy=pr,
            safety_modified_time=float(np.isin(modes, ("projected", "evading")).sum()) * self.dt,
            safety_stopped_time=float(np.isin(modes, ("slowing", "stopped")).sum()) * self.dt,
        )
        human = tuple(Span(a, tm.start, tm.end) for a, tm in zip(trial.actions_followed, trial.timings, strict=True))
        robot = tuple(Span(n, s, e if math.isfinite(e) else self.t) for n, s, e in self._spans)
        return EpisodeResult(metrics, log, human, robot)

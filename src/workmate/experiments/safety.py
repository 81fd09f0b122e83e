"""H1 in simulation: is the framework safe? (Cheng et al., RA-L 2020, Section VI.B, "H1").

**Work in progress, not yet a result:** in this loop the robot often hovers at the edge of the safe set near
the handover point and misses deliveries, always so with trajectory prediction on (0 of 6 deliveries in
``workmate experiment safety --trials 2 --aggressive-trials 2``); the distances and collision counts it reports
are not comparable with the paper's yet.

A closed loop at 30 Hz in simulated time. The robot (kinematic, ``q <- q + u dt``) delivers the tools the
person's plan needs (R1, R2, R3 in plan order), setting each down at the handover point
(:data:`EFFICIENCY`); a delivery starts when the person starts the step before the receiving step. The person is
an :class:`~workmate.sim.online.OnlineWorker`: they wait where they are for a tool and reach for it once the
robot has set it down and its TCP is :data:`RECEIVE_CLEARANCE` away. Every efficiency command goes through the
SSA safety controller, fed with the human capsules of the latest Kinect frame that has *arrived* (capture time +
latency <= t) and, with trajectory prediction on, the :class:`NetworkPredictor` prediction (shoulder, elbow,
wrist -> upper arm and forearm capsules over the next second, inflated by the prediction radius).

Workers:

* normal: the online worker doing the task.
* aggressive: the same, but once per trial, at a random moment of one random delivery (before its tool is released),
  the right hand is driven toward the robot's end effector *as it is now* (in the loop) at a speed drawn from
  :data:`LUNGE_SPEED` for a duration drawn from :data:`LUNGE_DURATION`, then returns at the same speed. The wrist,
  palm, hand tip and thumb move together; the elbow follows by two-link inverse kinematics (bone lengths and the
  elbow's swivel kept); if the target is out of arm's reach the upper body leans in (all other joints shift by the
  excess). The Kinect sees the moved arm (its noise and drops on top).

Labels for the predictor are the true actions (an oracle recognizer). The prediction radius is calibrated (95 %
per horizon step, :func:`calibrate_radius`) on simulated validation workers (none of S1..S8) unless a constant is
given.

Metrics per trial (true capsules, not the sensed ones): collision (some robot capsule at signed distance <= 0 from
some true human capsule), the minimum true distance (m), the time (s) the safety controller modified the command
(``projected``/``evading``) and the time it slowed or stopped the robot (``slowing``/``stopped``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from workmate.control import (
    EfficiencyConfig,
    EfficiencyController,
    SafetyController,
    SafetyParams,
    ToolCapsule,
    human_capsules,
    lr_mate_200id7l,
    robot_capsules,
    stack_capsules,
)
from workmate.control.geometry import CapsuleArray, capsule_distance_matrix
from workmate.control.robot import RobotModel
from workmate.errors import ConfigError
from workmate.prediction import DEFAULT_ADAPTATION, NetworkPredictor, Prediction, calibrate_radius
from workmate.sim import SUBJECTS, KinectConfig, OnlineWorker, Scene, load_scene
from workmate.task import load_task
from workmate.task.model import RobotAction, Task

FloatArray = npt.NDArray[np.float64]

#: Control rate (Hz), as the Kinect's.
CONTROL_HZ = 30.0
#: Hand speed (m/s) of an aggressive reach toward the robot, uniform. ASSUMED: point-to-point reaching peaks at
#: about 0.5-1.5 m/s (minimum-jerk reaches of 0.3-0.5 m in 0.5-1 s; Flash & Hogan 1985), under the ISO 13855
#: design value of 2.0 m/s for hand approach speed.
LUNGE_SPEED = (0.5, 1.5)
#: How long (s) the hand is driven toward the end effector before it returns, uniform (the brief: ~1-2 s).
LUNGE_DURATION = (1.0, 2.0)
#: Joints that move with the right wrist in a lunge.
HAND_JOINTS = ("wrist_right", "hand_right", "hand_tip_right", "thumb_right")
#: The robot's settings: the efficiency defaults, with the tools set down at the handover point (a tool stand
#: there, ASSUMED) rather than held out until the person takes them. The paper reports the minimum distance over
#: whole trials as 34.9-36.0 cm with no contact, which a hand-to-hand transfer (hand at the gripper) would not
#: give; with placing, the person's hand meets the tool after the robot has withdrawn.
EFFICIENCY = EfficiencyConfig(handover="place")
#: The person reaches for a tool set down at the handover point once the robot's TCP is this far (m) from it
#: (ASSUMED: people keep clear of a moving industrial arm; the paper: "human subjects were conservative around the
#: robot"). 0.3 m: the gripper capsule then clears a palm at the tool by about twice d_min.
RECEIVE_CLEARANCE = 0.3
#: The gripper (and the tool it holds) as a capsule on the flange, counted in the safety constraints and in the
#: distances and collisions reported.
GRIPPER = ToolCapsule()
SAFETY = SafetyParams(tool=GRIPPER)
#: A trial ends when the person is done and the robot idle, or at this time (s).
TIME_LIMIT = 150.0
#: A frame older than this (s, by arrival) makes the perception stale for the safety controller.
STALE_AFTER = 0.2


@dataclass(frozen=True)
class SafetyConfig:
    """Sizes and settings of :func:`run_safety` (SI units).

    ``trials``: normal trials per condition (the paper: 72; default 24, 3 per subject, to run in a few minutes);
    ``aggressive_trials``: per condition (the paper: 100). ``prediction_radius``: None to calibrate the radius
    (m) on validation workers, else a constant radius (m) for every horizon step.
    """

    trials: int = 24
    aggressive_trials: int = 100
    seed: int = 0
    prediction_radius: float | None = None
    calibration_subjects: int = 2
    kinect: KinectConfig = field(default_factory=KinectConfig)

    def __post_init__(self) -> None:
        for name in ("trials", "aggressive_trials", "calibration_subjects"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise ConfigError(f"SafetyConfig.{name}: {v!r} given, an integer >= 0 expected")
        if self.calibration_subjects < 1:
            raise ConfigError(f"SafetyConfig.calibration_subjects: {self.calibration_subjects} given, >= 1 expected")
        r = self.prediction_radius
        if r is not None and not (math.isfinite(r) and r >= 0):
            raise ConfigError(f"SafetyConfig.prediction_radius: {r!r} given, None or a finite radius >= 0 m expected")


@dataclass(frozen=True)
class TrialResult:
    """One closed-loop trial."""

    subject: str
    plan: int
    aggressive: bool
    prediction: bool
    collision: bool
    min_distance: float
    projected_time: float
    stopped_time: float
    duration: float
    handovers: int
    lunge_speed: float | None = None
    lunge_start: float | None = None


@dataclass(frozen=True)
class ConditionSummary:
    """Summary of the trials of one condition (distances in m, times in s)."""

    trials: int
    collisions: int
    min_distance_mean: float
    min_distance_std: float
    projected_time_mean: float
    stopped_time_mean: float


@dataclass(frozen=True)
class Trace:
    """Distance (m) over time (s) of one trial, for the figure."""

    t: list[float]
    distance: list[float]
    lunge: tuple[float, float] | None


@dataclass(frozen=True)
class SafetyResult:
    """``summary[worker][condition]`` with worker ``normal``/``aggressive``, condition ``tp_on``/``tp_off``."""

    config: dict[str, Any]
    radius: list[float]
    summary: dict[str, dict[str, ConditionSummary]]
    trials: list[TrialResult]
    traces: dict[str, Trace]

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` shape: ``normal``/``aggressive`` -> ``tp_on``/``tp_off`` -> the summary fields."""
        out: dict[str, Any] = {w: {c: asdict(s) for c, s in conds.items()} for w, conds in self.summary.items()}
        out["config"] = self.config
        out["prediction_radius"] = self.radius
        return out


# -- helpers ---------------------------------------------------------------------------------------------------


def robot_for(scene: Scene) -> RobotModel:
    """The LR Mate at the scene's robot base."""
    T = np.eye(4)
    T[:3, 3] = scene.robot_base
    return lr_mate_200id7l(base=T)


@lru_cache(maxsize=4)
def _calibrated_radius(seed: int, n_subjects: int) -> tuple[float, ...]:
    from workmate.experiments.prediction import default_trajectory_model
    from workmate.experiments.recognition import simulate_sensed, training_subjects
    from workmate.prediction import LabeledTrajectory

    task, scene = load_task("desktop_assembly"), load_scene("desktop_cell")
    model = default_trajectory_model()
    subjects = training_subjects(n_subjects, np.random.default_rng([seed, 77]), "V")
    episodes = [
        LabeledTrajectory.from_sensed(
            simulate_sensed(task, scene, s, i % len(task.plans), (seed, 77, i), KinectConfig())
        )
        for i, s in enumerate(subjects)
    ]
    r = calibrate_radius(lambda: NetworkPredictor(model, DEFAULT_ADAPTATION), episodes, stride=3)
    return tuple(float(x) for x in r)


def _clear_of_handover(eff: EfficiencyController, q: FloatArray) -> bool:
    """The delivery's tool is down and the TCP is :data:`RECEIVE_CLEARANCE` away from the handover point."""
    return eff.tool_released and float(np.linalg.norm(eff.tcp(q) - eff.scene.handover)) > RECEIVE_CLEARANCE


def _deliveries(task: Task, plan: int) -> list[tuple[RobotAction, int]]:
    """(robot action, index of the step that receives its tool) in plan order."""
    steps = task.plans[plan].steps
    return [(task.robot_actions[st.needs], i) for i, st in enumerate(steps) if st.needs is not None]


def _unit(v: FloatArray) -> FloatArray:
    n = float(np.linalg.norm(v))
    out: FloatArray = v / n if n > 1e-12 else np.zeros(3)
    return out


def _move_arm(xyz: FloatArray, joints: tuple[str, ...], w_goal: FloatArray) -> FloatArray:
    """The pose with the right wrist at ``w_goal`` (hand joints along, elbow by two-link IK, leaning in if needed)."""
    J = {n: i for i, n in enumerate(joints)}
    out = xyz.copy()
    s, e, w = xyz[J["shoulder_right"]], xyz[J["elbow_right"]], xyz[J["wrist_right"]]
    a, b = float(np.linalg.norm(e - s)), float(np.linalg.norm(w - e))
    reach = 0.97 * (a + b)
    d_vec = w_goal - s
    d = float(np.linalg.norm(d_vec))
    lean = np.zeros(3)
    if d > reach:
        # the upper body leans in by the excess
        lean = d_vec * (1.0 - reach / d)
        out += lean  # every joint; the arm is set below
        s = s + lean
        d_vec = w_goal - s
        d = reach
    d = max(d, abs(a - b) + 1e-3)
    u = _unit(d_vec)
    perp = (e - xyz[J["shoulder_right"]]) - float((e - xyz[J["shoulder_right"]]) @ u) * u
    v = _unit(perp)
    if not v.any():
        v = _unit(np.cross(u, np.array([0.0, 0.0, 1.0])))
    # law of cosines: b^2 = a^2 + d^2 - 2 a d cos(alpha)
    ca = float(np.clip((a * a + d * d - b * b) / (2.0 * a * d), -1.0, 1.0))
    e_new = s + a * (ca * u + math.sqrt(1.0 - ca * ca) * v)
    w_new = s + d * u
    shift = w_new - w
    for name in HAND_JOINTS:
        if name in J:
            out[J[name]] = xyz[J[name]] + shift
    out[J["elbow_right"]] = e_new
    return out


def _capsules(joints: tuple[str, ...], xyz: FloatArray) -> CapsuleArray:
    return stack_capsules(human_capsules({n: xyz[k] for k, n in enumerate(joints)}))


# -- one trial -------------------------------------------------------------------------------------------------


@dataclass
class _Lunge:
    delivery: int
    trigger_progress: float
    speed: float
    duration: float
    t_start: float | None = None
    offset: FloatArray = field(default_factory=lambda: np.zeros(3))
    done: bool = False


def run_trial(
    task: Task,
    scene: Scene,
    model: RobotModel,
    eff: EfficiencyController,
    subject: Any,
    plan: int,
    seed: tuple[int, ...],
    *,
    prediction: bool,
    aggressive: bool,
    radius: FloatArray,
    kinect: KinectConfig,
    trace: bool = False,
) -> tuple[TrialResult, Trace | None, list[tuple[float, float]]]:
    """One closed-loop trial; also the trace (if asked) and the (arrival time used, control time) log."""
    from workmate.experiments.prediction import default_trajectory_model

    rng = np.random.default_rng([*seed, 1])
    worker = OnlineWorker(task, task.plans[plan], scene, subject, list(seed), kinect=kinect, time_limit=TIME_LIMIT)
    joints = worker.trial.joints
    dt = 1.0 / CONTROL_HZ
    deliveries = _deliveries(task, plan)
    lunge: _Lunge | None = None
    if aggressive and deliveries:
        lunge = _Lunge(
            delivery=int(rng.integers(len(deliveries))),
            trigger_progress=float(rng.uniform(0.1, 0.6)),  # the release starts at 7/10 of a delivery
            speed=float(rng.uniform(*LUNGE_SPEED)),
            duration=float(rng.uniform(*LUNGE_DURATION)),
        )
    safety = SafetyController(model, SAFETY)
    predictor = NetworkPredictor(default_trajectory_model(), DEFAULT_ADAPTATION, radius=radius) if prediction else None
    pj = [joints.index(n) for n in predictor.joints] if predictor is not None else []
    n_steps = int(math.floor(TIME_LIMIT * CONTROL_HZ))
    seen_xyz = np.zeros((n_steps + 1, len(joints), 3))  # the true pose used at each control step (= capture)
    q = eff.q_rest.copy()
    eff._run = None
    next_delivery, active, reported = 0, False, False
    handovers = 0
    min_d = math.inf
    collision = False
    projected = stopped = 0.0
    k_frame = -1  # the latest frame fed
    pred: Prediction | None = None
    log: list[tuple[float, float]] = []
    tr_t: list[float] = []
    tr_d: list[float] = []
    t_end = n_steps
    k = 0
    for k in range(n_steps + 1):
        t = k * dt
        if k > t_end or (worker.finished(t) and not active and next_delivery == len(deliveries)):
            break
        trial = worker.trial
        i_true = worker.sample(t)
        xyz = trial.xyz[i_true]
        # the robot: a delivery starts when the person starts the step before the one that receives its tool
        pending = next_delivery < len(deliveries)
        if not active and pending and int(trial.step[i_true]) >= deliveries[next_delivery][1] - 1:
            eff.start(deliveries[next_delivery][0], q)
            active, reported = True, False
            next_delivery += 1
        cmd = eff.step(q, t, dt)
        # the aggressive hand
        if lunge is not None and not lunge.done:
            if (
                lunge.t_start is None
                and active
                and next_delivery - 1 == lunge.delivery
                and not eff.tool_released
                and cmd.progress >= lunge.trigger_progress
            ):
                lunge.t_start = t
                t_end = min(n_steps, k + int((lunge.duration + 3.0) * CONTROL_HZ))
            if lunge.t_start is not None:
                w0 = xyz[joints.index("wrist_right")]
                if t - lunge.t_start < lunge.duration:
                    goal = eff.tcp(q) - w0  # toward where the end effector is now
                else:
                    goal = np.zeros(3)
                step = goal - lunge.offset
                n = float(np.linalg.norm(step))
                lunge.offset = lunge.offset + (step if n <= lunge.speed * dt else step * (lunge.speed * dt / n))
                if t - lunge.t_start >= lunge.duration and not lunge.offset.any():
                    lunge.done = True
                if lunge.offset.any():
                    xyz = _move_arm(xyz, joints, w0 + lunge.offset)
        seen_xyz[k] = xyz
        # perception: the latest frame that has arrived (its noise on the true pose used at its capture)
        sensed = worker.sensed  # a frame's sensor error (xyz - true_xyz) is added to the pose used at its capture
        k_new = k_frame
        while k_new + 1 < len(sensed) and sensed.arrival_t[k_new + 1] <= t + 1e-9:
            k_new += 1
        for kf in range(k_frame + 1, k_new + 1):
            if predictor is not None and not sensed.dropped[kf]:
                P = seen_xyz[min(kf, k)][pj] + (sensed.xyz[kf] - sensed.true_xyz[kf])[pj]
                predictor.observe(float(sensed.t[kf]), P, str(sensed.motion[kf]), str(sensed.object[kf]))
        k_frame = k_new
        humans = None
        stale = True
        k_valid = k_frame
        while k_valid >= 0 and sensed.dropped[k_valid]:
            k_valid -= 1
        if k_valid >= 0:
            log.append((float(sensed.arrival_t[k_valid]), t))
            stale = t - float(sensed.arrival_t[k_valid]) > STALE_AFTER
            humans = _capsules(joints, seen_xyz[min(k_valid, k)] + sensed.xyz[k_valid] - sensed.true_xyz[k_valid])
        if predictor is not None:
            pred = predictor.predict()
        sc = safety.step(q, cmd.u_ref, humans, pred, t, dt, perception_stale=stale)
        if sc.mode in ("projected", "evading"):
            projected += dt
        elif sc.mode in ("slowing", "stopped"):
            stopped += dt
        # the true distance, at the state this step starts from
        robot, _ = robot_capsules(model, q, GRIPPER)
        d = float(capsule_distance_matrix(robot, _capsules(joints, xyz)).d.min())
        min_d = min(min_d, d)
        collision = collision or d <= 0.0
        if trace:
            tr_t.append(t)
            tr_d.append(d)
        # the tool is down and the robot clear: the person may take it
        if active and not reported and _clear_of_handover(eff, q):
            worker.tool_ready(deliveries[next_delivery - 1][0].object, t)
            reported = True
            handovers += 1
        if cmd.done:
            active = False
        q = q + sc.u * dt
    res = TrialResult(
        subject=subject.name,
        plan=plan,
        aggressive=aggressive,
        prediction=prediction,
        collision=collision,
        min_distance=min_d,
        projected_time=projected,
        stopped_time=stopped,
        duration=k * dt,
        handovers=handovers,
        lunge_speed=lunge.speed if lunge is not None else None,
        lunge_start=lunge.t_start if lunge is not None else None,
    )
    tr = None
    if trace:
        span = None
        if lunge is not None and lunge.t_start is not None:
            span = (lunge.t_start, lunge.t_start + lunge.duration)
        tr = Trace(tr_t, tr_d, span)
    return res, tr, log


# -- the experiment --------------------------------------------------------------------------------------------


def _summary(rows: list[TrialResult]) -> ConditionSummary:
    d = np.array([r.min_distance for r in rows]) if rows else np.zeros(0)
    return ConditionSummary(
        trials=len(rows),
        collisions=sum(r.collision for r in rows),
        min_distance_mean=float(d.mean()) if d.size else math.nan,
        min_distance_std=float(d.std(ddof=1)) if d.size > 1 else 0.0 if d.size else math.nan,
        projected_time_mean=float(np.mean([r.projected_time for r in rows])) if rows else math.nan,
        stopped_time_mean=float(np.mean([r.stopped_time for r in rows])) if rows else math.nan,
    )


@lru_cache(maxsize=1)
def _setup() -> tuple[Task, Scene, RobotModel, EfficiencyController]:
    task, scene = load_task("desktop_assembly"), load_scene("desktop_cell")
    model = robot_for(scene)
    return task, scene, model, EfficiencyController(model, scene, EFFICIENCY)


def _one(job: tuple[int, int, str, bool, tuple[float, ...], KinectConfig]) -> tuple[TrialResult, Trace | None]:
    """One trial of :func:`run_safety` (a top-level function, so that worker processes can run it)."""
    seed, i, worker, on, radius, kinect = job
    task, scene, model, eff = _setup()
    subject = SUBJECTS[i % len(SUBJECTS)]
    plan = (i // len(SUBJECTS) + i) % len(task.plans)
    r, tr, _ = run_trial(
        task,
        scene,
        model,
        eff,
        subject,
        plan,
        (seed, 1 if worker == "normal" else 2, i),
        prediction=on,
        aggressive=worker == "aggressive",
        radius=np.array(radius),
        kinect=kinect,
        trace=worker == "aggressive" and i == 0,
    )
    return r, tr


def run_safety(
    config: SafetyConfig | None = None, jobs: int = 1, progress: Callable[[int, int], None] | None = None
) -> SafetyResult:
    """H1: normal and aggressive workers, trajectory prediction on and off (paired: the same workers).

    ``jobs`` worker processes run the trials (the result does not depend on it); ``progress(done, total)`` is
    called after each trial."""
    cfg = config or SafetyConfig()
    if cfg.prediction_radius is None:
        radius = tuple(_calibrated_radius(cfg.seed, cfg.calibration_subjects))
    else:
        radius = (float(cfg.prediction_radius),) * 10
    plan_jobs = [
        (cfg.seed, i, worker, on, radius, cfg.kinect)
        for worker, n in (("normal", cfg.trials), ("aggressive", cfg.aggressive_trials))
        for on in (True, False)
        for i in range(n)
    ]
    results: list[tuple[TrialResult, Trace | None]] = []
    if jobs > 1 and len(plan_jobs) > 1:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(jobs, mp_context=multiprocessing.get_context("spawn")) as pool:
            for res in pool.map(_one, plan_jobs, chunksize=1):
                results.append(res)
                if progress is not None:
                    progress(len(results), len(plan_jobs))
    else:
        for job in plan_jobs:
            results.append(_one(job))
            if progress is not None:
                progress(len(results), len(plan_jobs))
    rows = [r for r, _ in results]
    traces = {("tp_on" if r.prediction else "tp_off"): tr for r, tr in results if tr is not None}
    summary: dict[str, dict[str, ConditionSummary]] = {}
    for worker, aggressive in (("normal", False), ("aggressive", True)):
        summary[worker] = {
            cond: _summary([r for r in rows if r.aggressive == aggressive and r.prediction == on])
            for cond, on in (("tp_on", True), ("tp_off", False))
        }
    conf = {k: v for k, v in asdict(cfg).items() if k != "kinect"}
    conf["kinect"] = asdict(cfg.kinect)
    return SafetyResult(config=conf, radius=list(radius), summary=summary, trials=rows, traces=traces)


def format_table(result: SafetyResult) -> str:
    """A plain-text table of the summary."""
    lines = [
        f"  {'worker':<11} {'prediction':<10} {'trials':>6} {'collisions':>10} {'min dist (m)':>15} "
        f"{'modified (s)':>12} {'stopped (s)':>11}"
    ]
    for worker, conds in result.summary.items():
        for cond, s in conds.items():
            lines.append(
                f"  {worker:<11} {cond:<10} {s.trials:>6} {s.collisions:>10} "
                f"{s.min_distance_mean:>7.3f} ± {s.min_distance_std:<5.3f} {s.projected_time_mean:>12.2f} "
                f"{s.stopped_time_mean:>11.2f}"
            )
    lines.append("  paper (H1): normal 34.9 ± 3 cm (off), 36.0 ± 2 cm (on), no collision; aggressive 64/100 vs 0/100")
    return "\n".join(lines)


def write_report(result: SafetyResult, out_dir: str | Path) -> Path:
    """Write ``safety.json`` (config, seed, summary, trials) and ``safety_distance.png``; returns the JSON path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = result.to_json()
    data["trials"] = [asdict(r) for r in result.trials]
    path = out / "safety.json"
    path.write_text(json.dumps(data, indent=2) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.5))
    for cond, label in (("tp_on", "trajectory prediction on"), ("tp_off", "trajectory prediction off")):
        tr = result.traces.get(cond)
        if tr is None:
            continue
        ax.plot(tr.t, tr.distance, label=label)
        if tr.lunge is not None and cond == "tp_on":
            ax.axvspan(*tr.lunge, color="0.9", label="hand driven at the robot")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("min. human-robot distance (m)")
    ax.set_title("aggressive worker, trial 0")
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "safety_distance.png", dpi=120)
    plt.close(fig)
    return path

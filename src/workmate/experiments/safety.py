"""H1 in simulation: is the framework safe? (Cheng et al., RA-L 2020, Section VI.B, "H1").

Each trial is an :class:`~workmate.episode.Episode` with the oracle planner (the true plan and step: H1 is about
safety, not recognition), so the robot brings each tool the person's plan needs as early as it can, and the
person, an online worker, waits where they are for it and reaches for it once it is down and the robot's TCP is
``receive_clearance`` away. Every efficiency command goes through the SSA safety controller, fed with the human
capsules of the latest Kinect frame that has *arrived* (capture time + latency <= t) and, with trajectory
prediction on, the :class:`NetworkPredictor` prediction (shoulder, elbow, wrist -> upper arm and forearm capsules
over the next second, inflated by the calibrated prediction radius, :func:`~workmate.episode.calibrated_radius`).
The predictor is fed the true action labels (the oracle's).

Workers:

* normal: the online worker doing the task.
* aggressive: the same, but once per trial, in one random delivery, at the start of a random phase before the
  tool is released (:data:`LUNGE_PHASES`), the right hand is driven toward the robot's end effector *as it is
  now* (in the loop) at a speed drawn from :data:`LUNGE_SPEED` for a duration drawn from :data:`LUNGE_DURATION`,
  then returns at the same speed; the trial ends 3 s after the lunge. The wrist, palm, hand tip and thumb move
  together; the elbow follows by two-link inverse kinematics (bone lengths and the elbow's swivel kept); if the
  target is out of arm's reach the upper body leans in (all other joints shift by the excess). The Kinect sees the
  moved arm (its noise and drops on top).

Metrics per trial (true capsules, not the sensed ones): collision (some robot capsule at signed distance <= 0 from
some true human capsule), the minimum true distance (m), the time (s) the safety controller modified the command
(``projected``/``evading``) and the time it slowed or stopped the robot (``slowing``/``stopped``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from workmate.episode import Episode, EpisodeConfig
from workmate.errors import ConfigError
from workmate.experiments.parallel import run_jobs
from workmate.scene import Scene, load_scene
from workmate.sim import SUBJECTS, KinectConfig
from workmate.sim.trials import calibrated_radius
from workmate.task import load_task
from workmate.task.model import Task

FloatArray = npt.NDArray[np.float64]

#: Hand speed (m/s) of an aggressive reach toward the robot, uniform. ASSUMED: point-to-point reaching peaks at
#: about 0.5-1.5 m/s (minimum-jerk reaches of 0.3-0.5 m in 0.5-1 s; Flash & Hogan 1985), under the ISO 13855
#: design value of 2.0 m/s for hand approach speed.
LUNGE_SPEED = (0.5, 1.5)
#: How long (s) the hand is driven toward the end effector before it returns, uniform (the brief: ~1-2 s).
LUNGE_DURATION = (1.0, 2.0)
#: The delivery phases a lunge may start in (the tool is still in the gripper).
LUNGE_PHASES = ("approach", "descend", "lift", "tuck", "transport", "set_down")
#: Joints that move with the right wrist in a lunge.
HAND_JOINTS = ("wrist_right", "hand_right", "hand_tip_right", "thumb_right")
#: A trial ends when the person is done and the robot idle, or at this time (s).
TIME_LIMIT = 150.0
#: The episodes' settings: the defaults (tools set down at the handover point, the gripper as a capsule on the
#: flange, counted in the constraints and in the distances and collisions reported), oracle planner. The paper
#: reports the minimum distance over whole trials as 34.9-36.0 cm with no contact, which a hand-to-hand transfer
#: (hand at the gripper) would not give; with placing, the person's hand meets the tool after the robot withdrew.
EPISODE = EpisodeConfig(mode="oracle", time_limit=TIME_LIMIT)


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
class SafetyTrial:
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
    trials: list[SafetyTrial]
    traces: dict[str, Trace]

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` shape: ``normal``/``aggressive`` -> ``tp_on``/``tp_off`` -> the summary fields."""
        out: dict[str, Any] = {w: {c: asdict(s) for c, s in conds.items()} for w, conds in self.summary.items()}
        out["config"] = self.config
        out["prediction_radius"] = self.radius
        return out


# -- the aggressive worker -------------------------------------------------------------------------------------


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


@dataclass
class Lunge:
    """An aggressive reach at the robot, as an :data:`~workmate.episode.Perturb` hook of the episode."""

    action: str  # the delivery it happens in
    phase: str  # the phase it starts in
    speed: float
    duration: float
    t_start: float | None = None
    offset: FloatArray = field(default_factory=lambda: np.zeros(3))
    done: bool = False

    def __call__(self, ep: Episode, t: float, xyz: FloatArray) -> FloatArray:
        if self.done:
            return xyz
        if self.t_start is None:
            if ep.system.current != self.action or ep.system.eff.phase != self.phase:
                return xyz
            self.t_start = t
            ep.t_end = min(ep.n_steps, ep.k + int((self.duration + 3.0) * ep.config.control_hz))
        joints = ep.worker.trial.joints
        w0 = xyz[joints.index("wrist_right")]
        # toward where the end effector is now, then back
        goal = ep.system.eff.tcp(ep.q) - w0 if t - self.t_start < self.duration else np.zeros(3)
        step = goal - self.offset
        n = float(np.linalg.norm(step))
        limit = self.speed * ep.dt
        self.offset = self.offset + (step if n <= limit else step * (limit / n))
        if t - self.t_start >= self.duration and not self.offset.any():
            self.done = True
        return _move_arm(xyz, joints, w0 + self.offset) if self.offset.any() else xyz


# -- one trial -------------------------------------------------------------------------------------------------


def run_trial(
    task: Task,
    scene: Scene,
    subject: Any,
    plan: int,
    seed: tuple[int, ...],
    *,
    prediction: bool,
    aggressive: bool,
    radius: npt.ArrayLike,
    kinect: KinectConfig,
    trace: bool = False,
) -> tuple[SafetyTrial, Trace | None, Episode]:
    """One closed-loop trial; also its distance trace (if asked) and the episode (its log)."""
    rng = np.random.default_rng([*seed, 1])
    deliveries = task.plans[plan].robot_actions_from(0, ())
    lunge: Lunge | None = None
    if aggressive and deliveries:
        lunge = Lunge(
            action=deliveries[int(rng.integers(len(deliveries)))],
            phase=LUNGE_PHASES[int(rng.integers(len(LUNGE_PHASES)))],
            speed=float(rng.uniform(*LUNGE_SPEED)),
            duration=float(rng.uniform(*LUNGE_DURATION)),
        )
    config = replace(EPISODE, prediction=prediction, kinect=kinect)
    ep = Episode(task, scene, subject, plan, list(seed), config, radius=radius, perturb=lunge)
    m = ep.run().metrics
    res = SafetyTrial(
        subject=subject.name,
        plan=plan,
        aggressive=aggressive,
        prediction=prediction,
        collision=m.collisions > 0,
        min_distance=m.min_distance,
        projected_time=m.safety_modified_time,
        stopped_time=m.safety_stopped_time,
        duration=ep.t,
        handovers=m.deliveries,
        lunge_speed=lunge.speed if lunge is not None else None,
        lunge_start=lunge.t_start if lunge is not None else None,
    )
    tr = None
    if trace:
        span = None
        if lunge is not None and lunge.t_start is not None:
            span = (lunge.t_start, lunge.t_start + lunge.duration)
        tr = Trace(list(ep.log.t), list(ep.log.distance), span)
    return res, tr, ep


# -- the experiment --------------------------------------------------------------------------------------------


def _summary(rows: list[SafetyTrial]) -> ConditionSummary:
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
def _setup() -> tuple[Task, Scene]:
    return load_task("desktop_assembly"), load_scene("desktop_cell")


def _one(job: tuple[int, int, str, bool, tuple[float, ...], KinectConfig]) -> tuple[SafetyTrial, Trace | None]:
    """One trial of :func:`run_safety` (a top-level function, so that worker processes can run it)."""
    seed, i, worker, on, radius, kinect = job
    task, scene = _setup()
    subject = SUBJECTS[i % len(SUBJECTS)]
    plan = (i // len(SUBJECTS) + i) % len(task.plans)
    r, tr, _ = run_trial(
        task,
        scene,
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
        radius = tuple(calibrated_radius(cfg.seed, cfg.calibration_subjects))
    else:
        radius = (float(cfg.prediction_radius),) * 10
    plan_jobs = [
        (cfg.seed, i, worker, on, radius, cfg.kinect)
        for worker, n in (("normal", cfg.trials), ("aggressive", cfg.aggressive_trials))
        for on in (True, False)
        for i in range(n)
    ]
    results = run_jobs(_one, plan_jobs, jobs, progress)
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

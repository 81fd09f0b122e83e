"""H2 in simulation: does plan recognition make the team faster? (Cheng et al., RA-L 2020, Section VI.B, "H2").

Six groups: plan recognition 0 (reactive), 1 (oracle: the true plan and step), 2 (proposed: the recognizer) x
trajectory prediction off/on. Every subject (S1..S8) does ``trials_per_subject`` trials per group; a trial is an
:class:`~workmate.episode.Episode`. The six groups see the *same* workers (subject, plan, seed), so the comparisons
are paired, as the paper's within-subject design. A subject's plans are drawn at random (the paper: "any plan").

Reported: completion time mean +- std per group; the reduction of the proposed system against the reactive one
(trajectory prediction on, the full system; also per prediction setting) and its gap to the oracle; paired t-tests
(scipy); per subject, MC and PR accuracy of the proposed groups (Table I from full episodes); collisions and
minimum distance; and, with ``sweep``, completion time of the proposed system (prediction on) at other thresholds.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from workmate.episode import Episode, EpisodeConfig, EpisodeMetrics
from workmate.errors import ConfigError
from workmate.experiments.parallel import run_jobs
from workmate.planning import DEFAULT_THRESHOLD
from workmate.scene import Scene, load_scene
from workmate.sim import SUBJECTS
from workmate.sim.trials import calibrated_radius
from workmate.task import load_task
from workmate.task.model import Task

#: plan recognition level -> planner mode (the paper's H2 factor).
MODES = {0: "reactive", 1: "oracle", 2: "proposed"}
GROUPS: tuple[tuple[int, int], ...] = tuple((pr, tp) for pr in (0, 1, 2) for tp in (0, 1))
#: The paper's H2 numbers (s), for the side-by-side table.
PAPER = {"reactive": 90.0, "reactive_std": 10.9, "proposed": 64.6, "proposed_std": 10.6, "reduction": 0.291}
TIME_LIMIT = 240.0


@dataclass(frozen=True)
class EfficiencyExperimentConfig:
    """Sizes of :func:`run_efficiency`. ``subjects``: the first n of S1..S8; ``sweep``: thresholds for the
    sensitivity run (proposed, prediction on), each with ``sweep_trials_per_subject`` trials per subject."""

    subjects: int = 8
    trials_per_subject: int = 3
    seed: int = 0
    threshold: float = DEFAULT_THRESHOLD
    sweep: tuple[float, ...] = ()
    sweep_trials_per_subject: int = 1

    def __post_init__(self) -> None:
        if not 1 <= self.subjects <= len(SUBJECTS):
            raise ConfigError(
                f"EfficiencyExperimentConfig.subjects: {self.subjects} given, 1..{len(SUBJECTS)} expected"
            )
        for name in ("trials_per_subject", "sweep_trials_per_subject"):
            if getattr(self, name) < 1:
                raise ConfigError(f"EfficiencyExperimentConfig.{name}: {getattr(self, name)} given, >= 1 expected")
        for th in (self.threshold, *self.sweep):
            if not 0.0 < th <= 1.0:
                raise ConfigError(f"EfficiencyExperimentConfig: threshold {th} given, a value in (0, 1] expected")


@dataclass(frozen=True)
class Trial:
    """One episode of the experiment."""

    subject: str
    trial: int
    plan: int
    plan_recognition: int
    trajectory_prediction: int
    threshold: float
    metrics: EpisodeMetrics


@dataclass(frozen=True)
class GroupSummary:
    plan_recognition: int
    trajectory_prediction: int
    trials: int
    finished: int
    completion_time_mean: float
    completion_time_std: float
    waiting_time_mean: float
    collisions: int
    min_distance_mean: float


@dataclass(frozen=True)
class EfficiencyResult:
    config: dict[str, Any]
    groups: list[GroupSummary]
    reduction_vs_reactive: float
    reduction_by_prediction: dict[str, float]
    oracle_gap: float  # mean completion time proposed - oracle (prediction on), s
    tests: dict[str, dict[str, float]]
    subjects: list[dict[str, Any]]
    sweep: list[dict[str, float]]
    trials: list[Trial]

    def to_json(self) -> dict[str, Any]:
        out = {k: v for k, v in asdict(self).items() if k != "trials"}
        out["paper"] = PAPER
        return out


# -- jobs --------------------------------------------------------------------------------------------------------


@lru_cache(maxsize=1)
def _setup() -> tuple[Task, Scene]:
    return load_task("desktop_assembly"), load_scene("desktop_cell")


def _plan_of(seed: int, subject: int, trial: int, n_plans: int) -> int:
    return int(np.random.default_rng([seed, 31, subject, trial]).integers(n_plans))


def _one(job: tuple[int, int, int, int, int, float, tuple[float, ...]]) -> Trial:
    """One episode (top level, for worker processes)."""
    seed, si, trial, pr, tp, threshold, radius = job
    task, scene = _setup()
    plan = _plan_of(seed, si, trial, len(task.plans))
    cfg = EpisodeConfig(mode=MODES[pr], prediction=bool(tp), threshold=threshold, time_limit=TIME_LIMIT)  # type: ignore[arg-type]
    ep = Episode(task, scene, SUBJECTS[si], plan, (seed, 41, si, trial), cfg, radius=radius)
    m = ep.run().metrics
    return Trial(SUBJECTS[si].name, trial, plan, pr, tp, threshold, m)


def _summary(pr: int, tp: int, rows: Sequence[Trial]) -> GroupSummary:
    t = np.array([r.metrics.completion_time for r in rows])
    return GroupSummary(
        plan_recognition=pr,
        trajectory_prediction=tp,
        trials=len(rows),
        finished=sum(r.metrics.finished for r in rows),
        completion_time_mean=float(t.mean()),
        completion_time_std=float(t.std(ddof=1)) if t.size > 1 else 0.0,
        waiting_time_mean=float(np.mean([r.metrics.waiting_time for r in rows])),
        collisions=sum(r.metrics.collisions for r in rows),
        min_distance_mean=float(np.mean([r.metrics.min_distance for r in rows])),
    )


def _paired(a: Sequence[Trial], b: Sequence[Trial]) -> dict[str, float]:
    """Paired t-test of completion times (the same workers in both groups): mean difference a - b (s), t, p."""
    from scipy import stats

    x = np.array([r.metrics.completion_time for r in a])
    y = np.array([r.metrics.completion_time for r in b])
    diff = x - y
    if x.size < 2 or not np.any(diff != diff[0]):
        return {"mean_difference": float(diff.mean()) if diff.size else math.nan, "t": math.nan, "p": math.nan}
    res = stats.ttest_rel(x, y)
    return {"mean_difference": float(diff.mean()), "t": float(res.statistic), "p": float(res.pvalue)}


def run_efficiency(
    config: EfficiencyExperimentConfig | None = None, jobs: int = 1, progress: Callable[[int, int], None] | None = None
) -> EfficiencyResult:
    """H2: the six groups on the same workers (and the threshold sweep, if asked), ``jobs`` processes."""
    cfg = config or EfficiencyExperimentConfig()
    radius = calibrated_radius(cfg.seed)
    main = [
        (cfg.seed, si, k, pr, tp, cfg.threshold, radius)
        for si in range(cfg.subjects)
        for k in range(cfg.trials_per_subject)
        for pr, tp in GROUPS
    ]
    sweep = [
        (cfg.seed, si, k, 2, 1, th, radius)
        for th in cfg.sweep
        if th != cfg.threshold
        for si in range(cfg.subjects)
        for k in range(cfg.sweep_trials_per_subject)
    ]
    trials = run_jobs(_one, main + sweep, jobs, progress)
    main_trials = trials[: len(main)]
    by_group = {g: [r for r in main_trials if (r.plan_recognition, r.trajectory_prediction) == g] for g in GROUPS}
    groups = [_summary(pr, tp, by_group[(pr, tp)]) for pr, tp in GROUPS]
    mean = {(g.plan_recognition, g.trajectory_prediction): g.completion_time_mean for g in groups}
    by_tp = {f"tp_{'on' if tp else 'off'}": (mean[(0, tp)] - mean[(2, tp)]) / mean[(0, tp)] for tp in (0, 1)}
    tests = {
        "proposed_vs_reactive": _paired(by_group[(2, 1)], by_group[(0, 1)]),
        "proposed_vs_oracle": _paired(by_group[(2, 1)], by_group[(1, 1)]),
        "proposed_prediction_on_vs_off": _paired(by_group[(2, 1)], by_group[(2, 0)]),
        "reactive_prediction_on_vs_off": _paired(by_group[(0, 1)], by_group[(0, 0)]),
    }
    subjects = []
    for si in range(cfg.subjects):
        name = SUBJECTS[si].name
        rows = [r for r in main_trials if r.subject == name and r.plan_recognition == 2]
        mc = np.array([r.metrics.mc_accuracy for r in rows])
        pr = np.array([r.metrics.pr_accuracy for r in rows])
        subjects.append(
            {
                "subject": name,
                "trials": len(rows),
                "mc_accuracy": float(mc.mean()),
                "mc_accuracy_std": float(mc.std(ddof=1)) if mc.size > 1 else 0.0,
                "pr_accuracy": float(pr.mean()),
                "pr_accuracy_std": float(pr.std(ddof=1)) if pr.size > 1 else 0.0,
                "action_accuracy": float(np.mean([r.metrics.action_accuracy for r in rows])),
                "corrected_action_accuracy": float(np.mean([r.metrics.corrected_action_accuracy for r in rows])),
            }
        )
    sweep_rows = []
    for th in sorted({cfg.threshold, *cfg.sweep}) if cfg.sweep else ():
        rows = [r for r in trials[len(main) :] if r.threshold == th]
        if th == cfg.threshold:  # the main run's proposed group, on the sweep's trials per subject
            rows = [r for r in by_group[(2, 1)] if r.trial < cfg.sweep_trials_per_subject]
        t = np.array([r.metrics.completion_time for r in rows])
        sweep_rows.append(
            {
                "threshold": th,
                "trials": len(rows),
                "completion_time_mean": float(t.mean()),
                "completion_time_std": float(t.std(ddof=1)) if t.size > 1 else 0.0,
            }
        )
    conf = asdict(cfg)
    conf["prediction_radius"] = list(radius)
    return EfficiencyResult(
        config=conf,
        groups=groups,
        reduction_vs_reactive=by_tp["tp_on"],
        reduction_by_prediction=by_tp,
        oracle_gap=mean[(2, 1)] - mean[(1, 1)],
        tests=tests,
        subjects=subjects,
        sweep=sweep_rows,
        trials=trials,
    )


# -- reports ------------------------------------------------------------------------------------------------------


def format_table(result: EfficiencyResult) -> str:
    lines = [
        f"  {'plan recognition':<20} {'prediction':<10} {'trials':>6} {'finished':>8} {'completion (s)':>16} "
        f"{'waiting (s)':>11} {'collisions':>10}"
    ]
    for g in result.groups:
        name = f"{g.plan_recognition} ({MODES[g.plan_recognition]})"
        lines.append(
            f"  {name:<20} {'on' if g.trajectory_prediction else 'off':<10} {g.trials:>6} {g.finished:>8} "
            f"{g.completion_time_mean:>8.1f} ± {g.completion_time_std:<5.1f} {g.waiting_time_mean:>11.1f} "
            f"{g.collisions:>10}"
        )
    t = result.tests["proposed_vs_reactive"]
    o = result.tests["proposed_vs_oracle"]
    lines += [
        f"  proposed vs reactive (prediction on): {100 * result.reduction_vs_reactive:+.1f} % less time "
        f"(paired t = {t['t']:.2f}, p = {t['p']:.2g}); prediction off: "
        f"{100 * result.reduction_by_prediction['tp_off']:+.1f} %",
        f"  proposed - oracle: {result.oracle_gap:+.1f} s (paired t = {o['t']:.2f}, p = {o['p']:.2g})",
        f"  paper (H2): reactive {PAPER['reactive']} ± {PAPER['reactive_std']} s, proposed {PAPER['proposed']} ± "
        f"{PAPER['proposed_std']} s (-29.1 %), the oracle 1.2 s faster than proposed",
        "",
        f"  {'subject':<8} {'MC acc (%)':>12} {'PR acc (%)':>12}   (proposed groups, full episodes)",
    ]
    for s in result.subjects:
        lines.append(
            f"  {s['subject']:<8} {100 * s['mc_accuracy']:>6.1f} ± {100 * s['mc_accuracy_std']:<4.1f} "
            f"{100 * s['pr_accuracy']:>6.1f} ± {100 * s['pr_accuracy_std']:<4.1f}"
        )
    if result.sweep:
        lines.append("")
        lines.append(
            "  threshold sweep (proposed, prediction on): "
            + ", ".join(f"{r['threshold']:.2f}: {r['completion_time_mean']:.1f} s" for r in result.sweep)
        )
    return "\n".join(lines)


def write_report(result: EfficiencyResult, out_dir: str | Path) -> Path:
    """``efficiency.json`` (summary and every trial) and ``efficiency.png`` (completion time per group, like the
    paper's H2 figure; the sweep beside it if run). Returns the JSON path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    data = result.to_json()
    data["trials"] = [asdict(r) for r in result.trials]
    path = out / "efficiency.json"
    path.write_text(json.dumps(data, indent=2) + "\n")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = 2 if result.sweep else 1
    fig, axes = plt.subplots(1, n, figsize=(5.5 * n, 3.8), squeeze=False)
    ax = axes[0, 0]
    main = [r for r in result.trials if r.threshold == result.config["threshold"]]
    data_g = [
        [r.metrics.completion_time for r in main if (r.plan_recognition, r.trajectory_prediction) == (pr, tp)]
        for pr, tp in GROUPS
    ]
    ax.boxplot(data_g, tick_labels=[f"PR{pr}\nTP{tp}" for pr, tp in GROUPS])
    ax.axhline(PAPER["reactive"], color="C3", ls="--", lw=0.8, label="paper: reactive")
    ax.axhline(PAPER["proposed"], color="C2", ls="--", lw=0.8, label="paper: proposed")
    ax.set_ylabel("completion time (s)")
    ax.set_title("H2: completion time per group")
    ax.legend(fontsize=7)
    if result.sweep:
        ax2 = axes[0, 1]
        th = [r["threshold"] for r in result.sweep]
        ax2.errorbar(
            th,
            [r["completion_time_mean"] for r in result.sweep],
            [r["completion_time_std"] for r in result.sweep],
            marker="o",
        )
        ax2.set_xlabel("threshold")
        ax2.set_ylabel("completion time (s)")
        ax2.set_title("proposed, prediction on")
    fig.tight_layout()
    fig.savefig(out / "efficiency.png", dpi=120)
    plt.close(fig)
    return path

"""The robot's planner of Algorithm 1 (paper Section V): which robot action to do now, from the plan belief.

Modes (the paper's H2 "plan recognition" = 0, 1, 2):

* ``proposed`` (2): the caller passes :meth:`Belief.from_estimate` of plan inference. If the best plan's
  probability reaches the threshold, the buffer is all its remaining robot actions from its matched position, in
  the plan's order: if its head is not ``current``, the robot recovers (Algorithm 1), even when ``current`` is
  needed later (the person needs the head first). Below it, the robot looks at the best two plans' next robot
  actions: equal, it does that one; different, it waits, but keeps ``current`` if either of the two still needs
  it (a tool a likely plan still needs is not put back on a doubt).
  A belief without a second plan, below the threshold, waits the same way.
* ``oracle`` (1): the same rules; the caller passes :meth:`Belief.certain` of the true plan and step.
* ``reactive`` (0): no belief; the robot learns of a human action once it is finished and helps within a
  subtask only. It delivers the tool a step needs once the finished human actions determine that step: every
  plan whose reference starts with ``finished_human`` continues with the same step of the same subtask. Within a
  subtask that holds as soon as the step before it is finished (desktop assembly: "H1 fetching the CPU fan"
  finished -> R1 for H2); at a subtask boundary it holds only when the precedence leaves a single subtask to
  start next (then a tool for that subtask's first step is brought, or a task whose subtask begins with a
  receiving step would never finish). In the desktop assembly no first step needs a tool, so the reactive robot
  never brings a tool for a subtask the person has not started.

``recover`` is Algorithm 1's "recover what robot is doing": True exactly when the robot is busy (``current``)
and the action to execute now is another one or none.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np
import numpy.typing as npt

from workmate.errors import ConfigError, UnknownActionError
from workmate.task.model import Plan, Task

if TYPE_CHECKING:
    from workmate.recognition.plan_inference import PlanEstimate

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]
#: How the planner chooses the robot's next action (see the module docstring); the safety controller's modes are
#: :data:`workmate.control.safety.Mode`.
PlannerMode = Literal["reactive", "oracle", "proposed"]
#: Algorithm 1's threshold on the best plan's posterior (paper Section V, Algorithm 1, line 14: 0.70).
DEFAULT_THRESHOLD = 0.70
#: Tolerance on the sum of a belief's posterior.
SUM_TOL = 1e-6


@dataclass(frozen=True)
class PlannerConfig:
    """``mode``: see the module docstring. ``threshold`` in (0, 1]: :data:`DEFAULT_THRESHOLD`, the paper's."""

    mode: PlannerMode = "proposed"
    threshold: float = DEFAULT_THRESHOLD

    def __post_init__(self) -> None:
        if self.mode not in get_args(PlannerMode):
            raise ConfigError(f"mode must be one of {', '.join(get_args(PlannerMode))}; got {self.mode!r}")
        if not 0.0 < self.threshold <= 1.0:  # NaN fails too
            raise ConfigError(f"threshold must lie in (0, 1], got {self.threshold}")


@dataclass(frozen=True, eq=False)
class Belief:
    """The plan belief the planner is told each step: posterior and matched step index per plan, best two."""

    posterior: FloatArray
    position: IntArray
    best: int
    second: int | None = None

    def __post_init__(self) -> None:
        p = np.array(self.posterior, dtype=np.float64)
        pos = np.asarray(self.position)
        if p.ndim != 1 or p.size == 0 or not np.all(np.isfinite(p)) or np.any(p < 0):
            raise ConfigError(f"belief posterior must be finite non-negative numbers, one per plan; got {p}")
        if abs(float(p.sum()) - 1.0) > SUM_TOL:
            raise ConfigError(f"belief posterior must sum to 1 (tolerance {SUM_TOL}); it sums to {p.sum()!r}")
        if pos.shape != p.shape or not np.issubdtype(pos.dtype, np.integer):
            raise ConfigError(f"belief position must be {p.size} integers (one per plan); got {self.position!r}")
        for name, g in (("best", self.best), ("second", self.second)):
            if g is not None and not 0 <= g < p.size:
                raise ConfigError(f"belief {name} plan index must lie in 0..{p.size - 1}; got {g}")
        if self.second == self.best:
            raise ConfigError(f"belief second plan must differ from the best; both are {self.best}")
        if p[self.best] < p.max():
            raise ConfigError(f"belief best plan {self.best} has P={p[self.best]:.3g}, below the maximum {p.max():.3g}")
        p.setflags(write=False)
        pos = pos.astype(np.int64)
        pos.setflags(write=False)
        object.__setattr__(self, "posterior", p)
        object.__setattr__(self, "position", pos)

    @classmethod
    def from_estimate(cls, est: PlanEstimate) -> Belief:
        return cls(est.posterior, est.position, est.best, est.second)

    @classmethod
    def certain(cls, n_plans: int, plan: int, position: int) -> Belief:
        """The oracle's belief: all mass on ``plan`` at step ``position`` (other plans' positions are 0)."""
        if not 0 <= plan < n_plans:
            raise ConfigError(f"certain plan index must lie in 0..{n_plans - 1}; got {plan}")
        p = np.zeros(n_plans)
        p[plan] = 1.0
        pos = np.zeros(n_plans, dtype=np.int64)
        pos[plan] = position
        return cls(p, pos, plan, None)


@dataclass(frozen=True)
class Decision:
    """One planner step: the robot action buffer, what to execute now (None = wait), whether to recover, why."""

    t: float
    buffer: tuple[str, ...]
    execute: str | None
    recover: bool
    reason: str


class Planner:
    """Algorithm 1's planner for one task. Deterministic and stateless in effect: the same inputs give the same
    decision (it only caches which plans match the finished human actions, for the reactive mode)."""

    def __init__(self, task: Task, config: PlannerConfig | None = None) -> None:
        self.task = task
        self.config = config or PlannerConfig()
        self.plans: tuple[Plan, ...] = task.plans
        self._lengths = np.array([len(p.steps) for p in self.plans])
        # per plan and step: (subtask name, index of the step within its subtask)
        self._where: list[list[tuple[str, int]]] = [
            [(s, i) for s in p.subtasks for i in range(len(task.subtask_by_name[s].steps))] for p in self.plans
        ]
        self._prefix: tuple[str, ...] = ()  # cache of the plans consistent with a finished-action prefix
        self._consistent: list[int] = list(range(len(self.plans)))

    def step(
        self,
        t: float,
        belief: Belief | None,
        *,
        done: Sequence[str],
        current: str | None,
        finished_human: Sequence[str] = (),
    ) -> Decision:
        """Decide at time ``t`` (s). ``done``: robot actions delivered; ``current``: the one under way or None;
        ``finished_human``: human actions finished so far, in order (used by the reactive mode only)."""
        self._check(done, current, finished_human)
        if self.config.mode == "reactive":
            buffer, reason, keep = self._reactive(tuple(finished_human), done)
        else:
            if belief is None:
                raise ConfigError(f"mode {self.config.mode!r} needs a Belief (from_estimate or certain); got None")
            buffer, reason, keep = self._proposed(self._checked(belief), done)
        if not buffer and current is not None and current in keep:
            buffer, reason = (current,), f"{reason}; keep {current} (still needed)"
        execute = buffer[0] if buffer else None
        return Decision(t, buffer, execute, current is not None and execute != current, f"{self.config.mode}: {reason}")

    # -- proposed and oracle ---------------------------------------------------------------------------
    def _proposed(self, b: Belief, done: Sequence[str]) -> tuple[tuple[str, ...], str, set[str]]:
        g1, g2, th = b.best, b.second, self.config.threshold
        n1, p1 = self.plans[g1].name, float(b.posterior[g1])
        rest1 = self.plans[g1].robot_actions_from(int(b.position[g1]), done)
        if p1 >= th:  # Algorithm 1, lines 14-15: nextActionSequence of the best plan
            return rest1, f"P({n1})={p1:.2f} >= {th:.2f}: remaining actions of {n1}", set()
        if g2 is None:
            return (), f"P({n1})={p1:.2f} < {th:.2f} and no second plan: wait", set(rest1)
        n2, p2 = self.plans[g2].name, float(b.posterior[g2])
        a1 = rest1[0] if rest1 else None
        a2 = self.plans[g2].next_robot_action(int(b.position[g2]), done)
        head = f"below threshold (P({n1})={p1:.2f}, P({n2})={p2:.2f} < {th:.2f}): "
        if a1 == a2:  # lines 16-20: the best two agree on the next action
            what = f"{n1} and {n2} agree on {a1}" if a1 else f"neither {n1} nor {n2} needs another robot action"
            return ((a1,) if a1 else ()), head + what, set()
        rest2 = self.plans[g2].robot_actions_from(int(b.position[g2]), done)
        return (), head + f"{n1} wants {a1 or 'nothing'}, {n2} wants {a2 or 'nothing'}: wait", set(rest1) | set(rest2)

    # -- reactive --------------------------------------------------------------------------------------
    def _reactive(self, finished: tuple[str, ...], done: Sequence[str]) -> tuple[tuple[str, ...], str, set[str]]:
        n = len(finished)
        consistent = self._consistent_with(finished)
        last = f"{finished[-1]} finished" if finished else "no human action finished yet"
        if not consistent:
            return (), f"the finished actions {', '.join(finished)} match no plan: wait", set()
        ongoing = [g for g in consistent if n < self._lengths[g]]
        if not ongoing:
            return (), f"{last}, every step is finished", set()
        keep = {a for g in ongoing for a in self.plans[g].robot_actions_from(n, done)}
        nexts = {(self._where[g][n], self.plans[g].steps[n]) for g in ongoing}
        if len(nexts) > 1:
            options = " or ".join(sorted(f"{s.action} ({w[0]})" for w, s in nexts))
            return (), f"{last}, the next step is {options}: wait", keep
        (((sub, i), s),) = nexts
        what = f"{last}, the next step {s.action} ({sub}{'' if i else ', the only subtask possible next'})"
        if s.needs is None:
            return (), f"{what} needs no robot action: wait", keep
        if s.needs in done:
            return (), f"{what} needs {s.needs}, already delivered: wait", keep
        return (s.needs,), f"{what} needs {s.needs}", keep

    def _consistent_with(self, finished: tuple[str, ...]) -> list[int]:
        """Plans whose reference starts with ``finished`` (extends the cached prefix when it can)."""
        k = len(self._prefix)
        if finished[:k] != self._prefix:
            k, self._consistent = 0, list(range(len(self.plans)))
        new = finished[k:]
        self._consistent = [g for g in self._consistent if self.plans[g].human_actions[k : len(finished)] == new]
        self._prefix = finished
        return self._consistent

    # -- validation ------------------------------------------------------------------------------------
    def _check(self, done: Sequence[str], current: str | None, finished: Sequence[str]) -> None:
        allowed = ", ".join(sorted(self.task.robot_actions))
        for what, names in (("done", done), ("current", () if current is None else (current,))):
            for a in names:
                if a not in self.task.robot_actions:
                    raise UnknownActionError(f"unknown robot action {a!r} in {what}; allowed robot actions: {allowed}")
        if current is not None and current in done:
            raise ConfigError(f"current robot action {current!r} is also in done {list(done)}")
        for a in finished:
            if a not in self.task.actions:
                raise UnknownActionError(
                    f"unknown human action {a!r} in finished_human; allowed: {', '.join(sorted(self.task.actions))}"
                )

    def _checked(self, b: Belief) -> Belief:
        if b.posterior.size != len(self.plans):
            raise ConfigError(f"belief has {b.posterior.size} plans, task {self.task.name!r} has {len(self.plans)}")
        bad = np.flatnonzero((b.position < 0) | (b.position >= self._lengths))
        if bad.size:
            g = int(bad[0])
            j, last = int(b.position[g]), int(self._lengths[g]) - 1
            raise ConfigError(f"belief position {j} of plan {self.plans[g].name} is outside its steps 0..{last}")
        return b

"""The plan library: every order of subtasks the precedence allows (all linear extensions).

Nobody lists plans by hand. A task with ``n`` unordered subtasks gives ``n!`` plans, a chain gives one.
Plans come in lexicographic order of the subtasks' order in the task, so the desktop assembly's plans are the
paper's Plan 1 ... Plan 6.

The count is computed before anything is enumerated (so a task that would be too large is rejected cheaply):
the subtasks split into independent groups (connected components of the precedence graph), whose orders
interleave freely, so ``count = multinomial(n; sizes) * prod(count(group))``, and each group is counted by
dynamic programming over its downward-closed sets.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from functools import cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from workmate.errors import ConfigError
from workmate.task.model import Plan, Step, Task

IntArray = npt.NDArray[np.int64]


def _predecessor_masks(task: Task) -> list[int]:
    """For each subtask i, a bitmask of the subtasks that must come before it (transitively closed)."""
    index = {s.name: i for i, s in enumerate(task.subtasks)}
    n = len(index)
    pred = [0] * n
    for a, b in task.precedence:
        pred[index[b]] |= 1 << index[a]
    changed = True
    while changed:  # transitive closure; n is small and the loop ends in at most n passes
        changed = False
        for i in range(n):
            closure = pred[i]
            for j in range(n):
                if pred[i] >> j & 1:
                    closure |= pred[j]
            if closure != pred[i]:
                pred[i], changed = closure, True
    return pred


def _components(n: int, pred: list[int]) -> list[list[int]]:
    parent = list(range(n))

    def find(x: int) -> int:
        while parent[x] != x:
            parent[x] = parent[parent[x]]
            x = parent[x]
        return x

    for i in range(n):
        for j in range(n):
            if pred[i] >> j & 1:
                parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return list(groups.values())


def _count_component(members: list[int], pred: list[int]) -> int:
    full = 0
    for i in members:
        full |= 1 << i

    @cache
    def count(done: int) -> int:
        if done == full:
            return 1
        return sum(count(done | 1 << i) for i in members if not done >> i & 1 and pred[i] & ~done == 0)

    return count(0)


def count_plans(task: Task) -> int:
    """The number of plans (linear extensions of the precedence), computed without enumerating them."""
    n = len(task.subtasks)
    pred = _predecessor_masks(task)
    total = math.factorial(n)
    for comp in _components(n, pred):
        total //= math.factorial(len(comp))
        if len(comp) > 1:
            total *= _count_component(comp, pred)
    return total


def iter_plan_orders(task: Task) -> Iterator[tuple[int, ...]]:
    """Subtask index orders the precedence allows, in lexicographic order."""
    n = len(task.subtasks)
    pred = _predecessor_masks(task)
    order: list[int] = []

    def extend(done: int) -> Iterator[tuple[int, ...]]:
        if len(order) == n:
            yield tuple(order)
            return
        for i in range(n):
            if not done >> i & 1 and pred[i] & ~done == 0:
                order.append(i)
                yield from extend(done | 1 << i)
                order.pop()

    yield from extend(0)


class Reference(NamedTuple):
    """Reference sequences of all plans as arrays ``(plans, N)``, padded with -1 past each plan's length.

    ``step[g, j]`` is the plan step that reference element ``j`` of plan ``g`` belongs to.
    """

    motion: IntArray
    object: IntArray
    step: IntArray
    lengths: IntArray


@dataclass(frozen=True, eq=False)
class PlanLibrary:
    """All plans of a task, with their reference sequences as arrays for vectorized plan inference.

    ``ref_motion[g, j]`` and ``ref_object[g, j]`` are the motion and object indices of the ``j``-th reference
    action of plan ``g``; plans shorter than the longest are padded with -1 and ``lengths`` gives each length.
    """

    task: Task
    plans: tuple[Plan, ...]
    ref_motion: IntArray
    ref_object: IntArray
    lengths: IntArray

    @classmethod
    def from_task(cls, task: Task) -> PlanLibrary:
        plans = []
        for g, order in enumerate(iter_plan_orders(task)):
            subs = [task.subtasks[i] for i in order]
            steps: tuple[Step, ...] = tuple(st for s in subs for st in s.steps)
            plans.append(Plan(index=g, subtasks=tuple(s.name for s in subs), steps=steps))
        n_max = max(len(p.steps) for p in plans)
        ref_m = np.full((len(plans), n_max), -1, dtype=np.int64)
        ref_o = np.full((len(plans), n_max), -1, dtype=np.int64)
        for g, p in enumerate(plans):
            for j, st in enumerate(p.steps):
                ref_m[g, j], ref_o[g, j] = task.encode(st.action)
        lengths = np.array([len(p.steps) for p in plans], dtype=np.int64)
        for arr in (ref_m, ref_o, lengths):
            arr.setflags(write=False)
        return cls(task=task, plans=tuple(plans), ref_motion=ref_m, ref_object=ref_o, lengths=lengths)

    def reference(self, rate_hz: float | None = None) -> Reference:
        """The plans' reference sequences for open-end DTW.

        ``rate_hz=None``: one element per action, the paper's reference. A rate: a *time-expanded* reference,
        each action repeated ``max(1, round(duration * rate_hz))`` times from its nominal ``duration``, so that
        skipping an action in the alignment costs in proportion to how long it lasts instead of one frame.
        """
        if rate_hz is None:
            counts = [np.ones(len(p.steps), dtype=np.int64) for p in self.plans]
        else:
            if not (np.isfinite(rate_hz) and rate_hz > 0):
                raise ConfigError(f"reference rate must be a positive number of Hz, got {rate_hz}")
            missing = [a.name for a in self.task.actions.values() if a.duration is None]
            if missing:
                raise ConfigError(
                    f"a time-expanded reference needs a nominal duration for every action of task "
                    f"{self.task.name!r}; actions {missing} have none (set `duration` in the task file)"
                )
            per_action = {a.name: max(1, round(float(a.duration or 0) * rate_hz)) for a in self.task.actions.values()}
            counts = [np.array([per_action[st.action] for st in p.steps], dtype=np.int64) for p in self.plans]
        lengths = np.array([c.sum() for c in counts], dtype=np.int64)
        shape = (len(self.plans), int(lengths.max()))
        motion, obj, step = (np.full(shape, -1, dtype=np.int64) for _ in range(3))
        for g, c in enumerate(counts):
            idx = np.repeat(np.arange(len(c)), c)
            step[g, : len(idx)] = idx
            motion[g, : len(idx)] = self.ref_motion[g, idx]
            obj[g, : len(idx)] = self.ref_object[g, idx]
        return Reference(motion, obj, step, lengths)

    def __len__(self) -> int:
        return len(self.plans)

    def consistent_plans(self, done: Sequence[str]) -> list[int]:
        """Plans whose reference sequence begins with the given human actions (the paper's PR correctness)."""
        prefix = tuple(done)
        return [p.index for p in self.plans if p.human_actions[: len(prefix)] == prefix]

    def shared_prefix(self, g: int) -> IntArray:
        """For every plan h, how many leading reference actions it shares with plan ``g``."""
        n = self.ref_motion.shape[1]
        same = (self.ref_motion == self.ref_motion[g]) & (self.ref_object == self.ref_object[g])
        same &= np.arange(n) < np.minimum(self.lengths, self.lengths[g])[:, None]
        # the first False along j is the prefix length (n when all agree)
        mismatch = np.concatenate([~same, np.ones((len(self.plans), 1), dtype=bool)], axis=1)
        return np.asarray(np.argmax(mismatch, axis=1), dtype=np.int64)

"""Task, motions, objects, actions, subtasks and plans (paper Section II, Fig. 1).

A *task* declares the motions a person can make, the objects they act on, the human actions (motion, object),
the robot actions, and the subtasks: each an ordered list of human actions, each step optionally needing a
robot action done before it (receiving screwdriver A needs delivering screwdriver A). Optional precedence
constraints order some subtasks before others. A *plan* is one order of all subtasks that the precedence
allows; the plan library (:mod:`workmate.task.plans`) generates every one of them.

Every check lives in :meth:`Task.__post_init__`, so a task built in Python is held to the same rules as a task
file; errors are :class:`~workmate.errors.TaskFileError` naming the source, the field and what is allowed.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

from workmate.errors import ReferencePositionError, TaskFileError, UnknownActionError

if TYPE_CHECKING:
    from workmate.task.plans import PlanLibrary

#: Default limit on the number of plans a task may generate (override per task file with ``max_plans``).
DEFAULT_MAX_PLANS = 100_000

#: Robot motions the controllers know how to execute.
ROBOT_MOTIONS = ("delivering",)


@dataclass(frozen=True)
class Action:
    """A human action: a motion applied to a target object (paper: action = {motion, object})."""

    name: str
    motion: str
    object: str
    description: str = ""
    #: Nominal duration in seconds (optional): used to time-expand reference sequences and by simulations.
    duration: float | None = None


@dataclass(frozen=True)
class RobotAction:
    """A robot action, e.g. R1 = delivering screwdriver A to the handover point."""

    name: str
    motion: str
    object: str
    description: str = ""


@dataclass(frozen=True)
class Step:
    """One human action of a subtask, and the robot action (if any) that must be done before it."""

    action: str
    needs: str | None = None


@dataclass(frozen=True)
class Subtask:
    """An ordered list of steps whose start and goal do not depend on other subtasks."""

    name: str
    steps: tuple[Step, ...]
    description: str = ""


@dataclass(frozen=True)
class Plan:
    """One order of all subtasks; its reference human action sequence and its robot action sequence."""

    index: int
    subtasks: tuple[str, ...]
    steps: tuple[Step, ...]

    @property
    def name(self) -> str:
        """``P1``, ``P2``, ... in library order (the paper's numbering for the desktop assembly)."""
        return f"P{self.index + 1}"

    @property
    def human_actions(self) -> tuple[str, ...]:
        """The reference sequence R of human action names."""
        return tuple(s.action for s in self.steps)

    @property
    def robot_actions(self) -> tuple[str, ...]:
        """The robot actions in the order the plan needs them."""
        return tuple(s.needs for s in self.steps if s.needs is not None)

    def robot_actions_from(self, j: int, done: Iterable[str] = ()) -> tuple[str, ...]:
        """Robot actions still needed from reference position ``j`` on (the step at ``j`` included).

        ``done`` lists robot actions already completed; they are left out.
        """
        if not 0 <= j < len(self.steps):
            raise ReferencePositionError(
                f"reference position {j!r} is outside plan {self.name}; allowed: 0..{len(self.steps) - 1}"
            )
        skip = set(done)
        return tuple(s.needs for s in self.steps[j:] if s.needs is not None and s.needs not in skip)

    def next_robot_action(self, j: int, done: Iterable[str] = ()) -> str | None:
        """The first robot action still needed from position ``j`` on, or None."""
        rest = self.robot_actions_from(j, done)
        return rest[0] if rest else None

    def next_human_action(self, j: int) -> str | None:
        """The first reference action after ``j`` that differs from the one at ``j`` (None at the end)."""
        if not 0 <= j < len(self.steps):
            raise ReferencePositionError(
                f"reference position {j!r} is outside plan {self.name}; allowed: 0..{len(self.steps) - 1}"
            )
        current = self.steps[j].action
        for s in self.steps[j + 1 :]:
            if s.action != current:
                return s.action
        return None

    def to_dict(self) -> dict[str, object]:
        return {
            "name": self.name,
            "subtasks": list(self.subtasks),
            "human_actions": list(self.human_actions),
            "robot_actions": list(self.robot_actions),
        }


def _duplicates(names: Iterable[str]) -> list[str]:
    seen: set[str] = set()
    dup: list[str] = []
    for n in names:
        if n in seen and n not in dup:
            dup.append(n)
        seen.add(n)
    return dup


def _choices(names: Iterable[str]) -> str:
    return ", ".join(sorted(names)) or "(none declared)"


def find_cycle(nodes: Iterable[str], edges: Iterable[tuple[str, str]]) -> list[str] | None:
    """A cycle of the directed graph as a closed list of nodes ``[a, b, ..., a]``, or None if it is acyclic."""
    succ: dict[str, list[str]] = {n: [] for n in nodes}
    for a, b in edges:
        succ[a].append(b)
    state: dict[str, int] = dict.fromkeys(succ, 0)  # 0 new, 1 on the stack, 2 done
    for root in succ:
        if state[root]:
            continue
        stack: list[tuple[str, int]] = [(root, 0)]
        path: list[str] = [root]
        state[root] = 1
        while stack:
            node, i = stack[-1]
            if i < len(succ[node]):
                stack[-1] = (node, i + 1)
                nxt = succ[node][i]
                if state[nxt] == 1:
                    return path[path.index(nxt) :] + [nxt]
                if state[nxt] == 0:
                    state[nxt] = 1
                    stack.append((nxt, 0))
                    path.append(nxt)
            else:
                state[node] = 2
                stack.pop()
                path.pop()
    return None


@dataclass(frozen=True)
class Task:
    """A collaborative task. Build it from a file with :func:`workmate.task.load_task` or directly.

    ``precedence`` holds pairs ``(before, after)`` of subtask names. ``max_plans`` bounds the plan library;
    a task that would generate more plans is rejected with the count it would have.
    """

    name: str
    motions: tuple[str, ...]
    objects: tuple[str, ...]
    actions: Mapping[str, Action]
    subtasks: tuple[Subtask, ...]
    robot_actions: Mapping[str, RobotAction] = field(default_factory=dict)
    precedence: tuple[tuple[str, str], ...] = ()
    description: str = ""
    max_plans: int = DEFAULT_MAX_PLANS
    source: str = "<python>"

    def __post_init__(self) -> None:
        self._validate()

    def _fail(self, fld: str, message: str) -> TaskFileError:
        return TaskFileError(self.source, fld, message)

    def _validate(self) -> None:
        if not self.name:
            raise self._fail("name", "the task needs a non-empty name")
        for fld, names in (("motions", self.motions), ("objects", self.objects)):
            if not names:
                raise self._fail(fld, f"the task declares no {fld}; declare at least one")
            dup = _duplicates(names)
            if dup:
                raise self._fail(fld, f"duplicate names {dup}; each name may appear once")
        if not self.actions:
            raise self._fail("actions", "the task declares no human actions; declare at least one")
        if not self.subtasks:
            raise self._fail("subtasks", "the task has no subtasks (an empty task); declare at least one")
        clash = set(self.actions) & set(self.robot_actions)
        if clash:
            raise self._fail("robot_actions", f"names {sorted(clash)} are used for both a human and a robot action")
        for key, a in self.actions.items():
            if key != a.name:
                raise self._fail(f"actions.{key}", f"key {key!r} differs from the action's name {a.name!r}")
            if a.motion not in self.motions:
                raise self._fail(
                    f"actions.{key}.motion",
                    f"unknown motion {a.motion!r}; allowed motions: {_choices(self.motions)}",
                )
            if a.object not in self.objects:
                raise self._fail(
                    f"actions.{key}.object",
                    f"unknown object {a.object!r}; allowed objects: {_choices(self.objects)}",
                )
            if a.duration is not None and not (math.isfinite(a.duration) and a.duration > 0):
                raise self._fail(f"actions.{key}.duration", f"must be a positive number of seconds, got {a.duration}")
        pairs = [(a.motion, a.object) for a in self.actions.values()]
        for mo in _duplicates(f"{m}/{o}" for m, o in pairs):
            same = [a.name for a in self.actions.values() if f"{a.motion}/{a.object}" == mo]
            raise self._fail("actions", f"actions {same} are the same (motion, object) pair {mo}")
        for key, r in self.robot_actions.items():
            if key != r.name:
                raise self._fail(f"robot_actions.{key}", f"key {key!r} differs from the name {r.name!r}")
            if r.motion not in ROBOT_MOTIONS:
                raise self._fail(
                    f"robot_actions.{key}.motion",
                    f"unknown robot motion {r.motion!r}; allowed: {_choices(ROBOT_MOTIONS)}",
                )
            if r.object not in self.objects:
                raise self._fail(
                    f"robot_actions.{key}.object",
                    f"unknown object {r.object!r}; allowed objects: {_choices(self.objects)}",
                )
        dup = _duplicates(s.name for s in self.subtasks)
        if dup:
            raise self._fail("subtasks", f"duplicate subtask names {dup}; each name may appear once")
        used: set[str] = set()
        for s in self.subtasks:
            if not s.steps:
                raise self._fail(f"subtasks.{s.name}.steps", "a subtask needs at least one step")
            for i, st in enumerate(s.steps):
                if st.action not in self.actions:
                    raise self._fail(
                        f"subtasks.{s.name}.steps[{i}]",
                        f"unknown action {st.action!r}; allowed actions: {_choices(self.actions)}",
                    )
                if st.needs is not None and st.needs not in self.robot_actions:
                    raise self._fail(
                        f"subtasks.{s.name}.steps[{i}].needs",
                        f"unknown robot action {st.needs!r}; allowed: {_choices(self.robot_actions)}",
                    )
                used.add(st.action)
        unused = [a for a in self.actions if a not in used]
        if unused:
            raise self._fail("actions", f"actions {unused} are used in no subtask; use or remove them")
        subtask_names = [s.name for s in self.subtasks]
        for i, pair in enumerate(self.precedence):
            if len(pair) != 2:
                raise self._fail(f"precedence[{i}]", f"expected a pair [before, after], got {list(pair)}")
            for sub in pair:
                if sub not in subtask_names:
                    raise self._fail(
                        f"precedence[{i}]", f"unknown subtask {sub!r}; allowed subtasks: {_choices(subtask_names)}"
                    )
            if pair[0] == pair[1]:
                raise self._fail(f"precedence[{i}]", f"subtask {pair[0]!r} cannot precede itself")
        cycle = find_cycle(subtask_names, self.precedence)
        if cycle:
            raise self._fail("precedence", f"the constraints form a cycle: {' -> '.join(cycle)}")
        if self.max_plans < 1:
            raise self._fail("max_plans", f"must be a positive integer, got {self.max_plans}")
        from workmate.task.plans import count_plans

        n_plans = count_plans(self)
        if n_plans > self.max_plans:
            raise self._fail(
                "subtasks",
                f"this task would generate {n_plans:,} plans, more than the limit of {self.max_plans:,}; "
                "add precedence constraints or raise max_plans",
            )

    # -- lookups ---------------------------------------------------------------------------------------
    @cached_property
    def motion_index(self) -> dict[str, int]:
        return {m: i for i, m in enumerate(self.motions)}

    @cached_property
    def object_index(self) -> dict[str, int]:
        return {o: i for i, o in enumerate(self.objects)}

    @cached_property
    def subtask_by_name(self) -> dict[str, Subtask]:
        return {s.name: s for s in self.subtasks}

    @cached_property
    def library(self) -> PlanLibrary:
        """Every plan the precedence allows (generated once, on first use)."""
        from workmate.task.plans import PlanLibrary

        return PlanLibrary.from_task(self)

    @property
    def plans(self) -> tuple[Plan, ...]:
        return self.library.plans

    def action_for(self, motion: str, obj: str) -> Action | None:
        """The task's action with this motion and object, or None if the pair is not an action of the task."""
        for a in self.actions.values():
            if a.motion == motion and a.object == obj:
                return a
        return None

    def encode(self, action: Action | str | tuple[str, str]) -> tuple[int, int]:
        """(motion index, object index) of an observed action.

        Accepts an :class:`Action`, an action name of the task, or a ``(motion, object)`` pair. Any pair of a
        known motion and a known object is a valid observation (a classifier may report a motion with an object
        that no action of the task combines); an unknown name raises :class:`UnknownActionError`.
        """
        if isinstance(action, Action):
            motion, obj = action.motion, action.object
        elif isinstance(action, str):
            if action not in self.actions:
                raise UnknownActionError(
                    f"task {self.name!r} has no action {action!r}; allowed actions: {_choices(self.actions)}"
                )
            a = self.actions[action]
            motion, obj = a.motion, a.object
        else:
            try:
                motion, obj = action
            except (TypeError, ValueError):
                raise UnknownActionError(
                    f"an observed action is an Action, an action name or a (motion, object) pair; got {action!r}"
                ) from None
        if motion not in self.motion_index:
            raise UnknownActionError(
                f"task {self.name!r} has no motion {motion!r}; allowed motions: {_choices(self.motions)}"
            )
        if obj not in self.object_index:
            raise UnknownActionError(
                f"task {self.name!r} has no object {obj!r}; allowed objects: {_choices(self.objects)}"
            )
        return self.motion_index[motion], self.object_index[obj]

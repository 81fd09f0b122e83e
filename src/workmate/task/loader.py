"""Loading task files (YAML) and the built-in tasks.

The file format (see ``builtin/desktop_assembly.yaml`` for a complete example)::

    name: my_task
    description: free text
    motions: [fetching, screwing]            # names, each once
    objects: [part, screwdriver]
    actions:                    # human actions: name -> motion, object, optional nominal duration (s)
      fetch_part: {motion: fetching, object: part}
      screw_part: {motion: screwing, object: part, description: screwing the part, duration: 6.0}
    robot_actions:                           # optional
      deliver_screwdriver: {motion: delivering, object: screwdriver}
    subtasks:                                # in order; each an ordered list of steps
      mount_part:
        steps:
          - fetch_part                       # a step is an action name ...
          - {action: screw_part, needs: deliver_screwdriver}   # ... or an action and the robot action it needs
    precedence:                              # optional: [before, after] pairs of subtasks
      - [mount_part, other_subtask]
    max_plans: 100000                        # optional limit on the generated plan library

Files are read with ``yaml.safe_load`` semantics (plus a check for duplicate keys, which plain YAML silently
drops). Every problem raises :class:`~workmate.errors.TaskFileError` naming the file and the field.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from workmate.errors import TaskFileError
from workmate.task.model import DEFAULT_MAX_PLANS, Action, RobotAction, Step, Subtask, Task
from workmate.yamlfile import read_yaml

BUILTIN_TASKS = ("desktop_assembly", "card_task")


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class _ActionSpec(_Strict):
    motion: str
    object: str
    description: str = ""
    duration: float | None = None


class _RobotActionSpec(_Strict):
    motion: str = "delivering"
    object: str
    description: str = ""


class _StepSpec(_Strict):
    action: str
    needs: str | None = None


class _SubtaskSpec(_Strict):
    steps: list[str | _StepSpec]
    description: str = ""


class _TaskSpec(_Strict):
    name: str
    description: str = ""
    motions: list[str]
    objects: list[str]
    actions: dict[str, _ActionSpec]
    robot_actions: dict[str, _RobotActionSpec] = Field(default_factory=dict)
    subtasks: dict[str, _SubtaskSpec]
    precedence: list[list[str]] = Field(default_factory=list)
    max_plans: int = DEFAULT_MAX_PLANS


def _model_at(loc: tuple[int | str, ...]) -> type[BaseModel]:
    """The schema model that holds the field at ``loc`` (for listing its allowed fields)."""
    if len(loc) <= 1:
        return _TaskSpec
    if loc[0] == "subtasks" and len(loc) > 3:
        return _StepSpec
    models: dict[str, type[BaseModel]] = {
        "actions": _ActionSpec,
        "robot_actions": _RobotActionSpec,
        "subtasks": _SubtaskSpec,
    }
    return models.get(str(loc[0]), _TaskSpec)


def _validation_error(source: str, exc: ValidationError) -> TaskFileError:
    """One clear message from pydantic's errors: unknown fields (likely typos) first, with the allowed fields."""
    errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
    err = errors[0]
    loc = tuple(p for p in err["loc"] if not str(p).startswith(("function-", "str", "_StepSpec")))
    where = ".".join(str(p) for p in loc) or "(top level)"
    if err["type"] == "extra_forbidden":
        allowed = ", ".join(_model_at(loc).model_fields)
        message = f"unknown field {str(loc[-1])!r}; allowed fields: {allowed}"
    elif err["type"] == "missing":
        allowed = ", ".join(_model_at(loc).model_fields)
        message = f"required field {str(loc[-1])!r} is missing; allowed fields: {allowed}"
    else:
        message = f"{err['msg']} (given: {err.get('input')!r})"
    more = len(errors) - 1
    return TaskFileError(source, where, message + (f" (and {more} more problem{'s' * (more > 1)})" if more else ""))


def task_from_dict(data: object, source: str = "<dict>") -> Task:
    """Validate a parsed task document and build the :class:`Task`."""
    if not isinstance(data, dict):
        raise TaskFileError(source, "(top level)", f"expected a mapping of task fields, got {type(data).__name__}")
    try:
        spec = _TaskSpec.model_validate(data)
    except ValidationError as exc:
        raise _validation_error(source, exc) from None
    subtasks = tuple(
        Subtask(
            name=name,
            steps=tuple(Step(s) if isinstance(s, str) else Step(s.action, s.needs) for s in sub.steps),
            description=sub.description,
        )
        for name, sub in spec.subtasks.items()
    )
    return Task(
        name=spec.name,
        description=spec.description,
        motions=tuple(spec.motions),
        objects=tuple(spec.objects),
        actions={k: Action(k, a.motion, a.object, a.description, a.duration) for k, a in spec.actions.items()},
        robot_actions={k: RobotAction(k, r.motion, r.object, r.description) for k, r in spec.robot_actions.items()},
        subtasks=subtasks,
        precedence=tuple(tuple(p) for p in spec.precedence),  # type: ignore[misc]  # length checked in Task
        max_plans=spec.max_plans,
        source=source,
    )


def load_task(name_or_path: str | Path) -> Task:
    """Load a built-in task by name (``desktop_assembly``, ``card_task``) or a task file by path."""
    data, source = read_yaml(name_or_path, "workmate.task", BUILTIN_TASKS, "task", TaskFileError)
    return task_from_dict(data, source)

"""Tasks, their subtasks and precedence, and the generated plan library."""

from workmate.task.loader import BUILTIN_TASKS, load_task, task_from_dict
from workmate.task.model import Action, Plan, RobotAction, Step, Subtask, Task
from workmate.task.plans import PlanLibrary, Reference, count_plans

__all__ = [
    "BUILTIN_TASKS",
    "Action",
    "Plan",
    "PlanLibrary",
    "Reference",
    "RobotAction",
    "Step",
    "Subtask",
    "Task",
    "count_plans",
    "load_task",
    "task_from_dict",
]

"""The robot's planner of Algorithm 1 and its modes (reactive, oracle, proposed)."""

from workmate.planning.planner import DEFAULT_THRESHOLD, Belief, Decision, Planner, PlannerConfig, PlannerMode

__all__ = ["DEFAULT_THRESHOLD", "Belief", "Decision", "Planner", "PlannerConfig", "PlannerMode"]

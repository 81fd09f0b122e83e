"""A small valid task document shared by the task and CLI tests (each test copies it before editing)."""

from __future__ import annotations

from typing import Any

MINI_TASK_DOC: dict[str, Any] = {
    "name": "mini",
    "description": "a small valid task",
    "motions": ["fetching", "screwing"],
    "objects": ["part", "lid", "tool"],
    "actions": {
        "fetch_part": {"motion": "fetching", "object": "part"},
        "screw_part": {"motion": "screwing", "object": "part"},
        "fetch_lid": {"motion": "fetching", "object": "lid"},
    },
    "robot_actions": {"deliver_tool": {"motion": "delivering", "object": "tool"}},
    "subtasks": {
        "mount_part": {"steps": ["fetch_part", {"action": "screw_part", "needs": "deliver_tool"}]},
        "place_lid": {"steps": ["fetch_lid"]},
    },
}

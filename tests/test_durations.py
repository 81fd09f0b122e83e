"""Nominal action durations from labelled recordings, and the task file written with them."""

from __future__ import annotations

import difflib
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from workmate.cli import app
from workmate.perception import Recording, save_recording
from workmate.task import DurationError, estimate_durations, load_task, write_durations
from workmate.task.durations import label_runs, with_durations

runner = CliRunner()
RATE = 30.0
TASK = load_task("desktop_assembly")


def labelled(runs: Sequence[tuple[str, str, int]], rate: float = RATE, source: str = "<synthetic>") -> Recording:
    """A recording whose labels are ``runs`` of (motion, object, frames), at ``rate`` Hz (positions irrelevant)."""
    motion = tuple(m for m, _, n in runs for _ in range(n))
    obj = tuple(o for _, o, n in runs for _ in range(n))
    n = len(motion)
    return Recording(
        t=np.arange(n) / rate,
        joints=("wrist_right",),
        xyz=np.full((n, 1, 3), 0.5),
        valid=np.ones((n, 1), dtype=bool),
        motion=motion,
        object=obj,
        source=source,
    )


def test_runs_and_their_durations() -> None:
    rec = labelled([("fetching", "cpu_fan", 60), ("", "", 15), ("screwing", "cpu_fan", 90)])
    runs = label_runs(rec)
    assert [(m, o) for m, o, _ in runs] == [("fetching", "cpu_fan"), ("", ""), ("screwing", "cpu_fan")]
    # 60 frames from the first to the first frame after: 2.0 s; the last run ends one frame period after its last
    assert [d for _, _, d in runs] == pytest.approx([2.0, 0.5, 3.0])


def test_the_median_of_each_actions_runs_and_the_counts() -> None:
    recs = [
        labelled([("fetching", "cpu_fan", 60), ("screwing", "cpu_fan", 180), ("fetching", "system_fan", 75)]),
        labelled([("fetching", "cpu_fan", 90), ("", "", 30), ("screwing", "cpu_fan", 240)]),
        labelled([("fetching", "cpu_fan", 600), ("walking", "cpu_fan", 30), ("screwing", "lid", 10)]),
    ]
    est = estimate_durations(TASK, recs)
    assert est.recordings == 3
    h1, h3, h4 = est.estimates["H1"], est.estimates["H3"], est.estimates["H4"]
    assert (h1.count, h1.median, h1.low, h1.high) == (3, pytest.approx(3.0), pytest.approx(2.0), pytest.approx(20.0))
    assert (h3.count, h3.median) == (2, pytest.approx(7.0))  # (6 + 8) / 2
    assert (h4.count, h4.median) == (1, pytest.approx(2.5))
    assert set(est.estimates) == {"H1", "H3", "H4"}  # unseen actions are not estimated
    assert est.skipped["unlabelled"] == 1 and est.skipped["not in the task"] == 2  # walking; (screwing, lid)
    # motion labels only: an action found by its motion where the motion has one action
    only_motion = labelled([("taping", "", 150), ("screwing", "", 30)])
    est2 = estimate_durations(TASK, [only_motion])
    assert est2.estimates["H7"].median == pytest.approx(5.0) and est2.skipped["object unknown"] == 1


def test_unusable_runs_and_recordings() -> None:
    long = labelled([("cutting", "tape", 20)], rate=0.02)  # 20 frames at 50 s each: 1000 s, beyond 600 s
    assert estimate_durations(TASK, [long]).skipped["duration out of range"] == 1
    nolabels = Recording(t=np.arange(3.0), joints=("wrist_right",), xyz=np.zeros((3, 1, 3)), valid=np.ones((3, 1)))
    with pytest.raises(DurationError, match="no per-frame motion labels"):
        estimate_durations(TASK, [nolabels])
    with pytest.raises(DurationError, match="no recordings"):
        estimate_durations(TASK, [])


TASK_TEXT = """\
# my task: a comment that must survive
name: mini
motions: [fetching, screwing]
objects: [part, lid, tool]
actions:
  fetch_part: {motion: fetching, object: part, duration: 2.0}   # flow, with a duration
  screw_part: {motion: screwing, object: part}
  fetch_lid:
    motion: fetching
    object: lid
    description: block style, no duration
robot_actions:
  deliver_tool: {motion: delivering, object: tool}
subtasks:
  mount_part:
    steps: [fetch_part, {action: screw_part, needs: deliver_tool}]
  place_lid:
    steps: [fetch_lid]
precedence:
  - [mount_part, place_lid]
"""


def test_the_task_file_keeps_everything_but_the_durations(tmp_path: Path) -> None:
    text = with_durations(TASK_TEXT, {"fetch_part": 1.5, "screw_part": 4.25, "fetch_lid": 2.0})
    assert "# my task: a comment that must survive" in text and "# flow, with a duration" in text
    assert "fetch_part: {motion: fetching, object: part, duration: 1.5}" in text
    assert "screw_part: {motion: screwing, object: part, duration: 4.25}" in text
    assert "  fetch_lid:\n    duration: 2.0\n    motion: fetching\n" in text
    # only those lines changed
    diff = [line[0] for line in difflib.ndiff(TASK_TEXT.splitlines(), text.splitlines()) if line[:1] in "+-"]
    assert sorted(diff) == ["+", "+", "+", "-", "-"]  # two lines edited, one added
    src = tmp_path / "mini.yaml"
    src.write_text(TASK_TEXT)
    task = load_task(src)
    recs = [labelled([("fetching", "part", 45), ("screwing", "part", 120), ("fetching", "lid", 66)])]
    new = write_durations(task, estimate_durations(task, recs), tmp_path / "new.yaml")
    again = load_task(tmp_path / "new.yaml")
    assert {k: a.duration for k, a in again.actions.items()} == {"fetch_part": 1.5, "screw_part": 4.0, "fetch_lid": 2.2}
    assert again.plans == new.plans and [p.name for p in again.plans] == [p.name for p in task.plans]


def test_cli_task_durations(tmp_path: Path) -> None:
    paths = []
    for i, n in enumerate((60, 90, 75)):
        p = tmp_path / f"r{i}.npz"
        save_recording(labelled([("fetching", "cpu_fan", n), ("screwing", "cpu_fan", 210)]), p)
        paths.append(str(p))
    out = tmp_path / "desk.yaml"
    res = runner.invoke(app, ["task", "durations", "desktop_assembly", *paths, "--out", str(out), "--json"])
    assert res.exit_code == 0, res.output
    doc = json.loads(res.stdout)
    assert doc["estimates"]["H1"]["count"] == 3 and doc["estimates"]["H1"]["median"] == pytest.approx(2.5)
    t = load_task(out)
    assert t.actions["H1"].duration == 2.5 and t.actions["H3"].duration == 7.0  # 210 frames; H3 was 7.0 too
    assert t.actions["H7"].duration == TASK.actions["H7"].duration  # not seen: kept
    assert "# Nominal durations" in out.read_text()  # the built-in file's comments are kept
    again = runner.invoke(app, ["task", "durations", "desktop_assembly", *paths, "--out", str(out)])
    assert again.exit_code == 2 and "--force" in again.output
    onto = runner.invoke(app, ["task", "durations", str(out), *paths, "--out", str(out), "--force"])
    assert onto.exit_code == 2 and "input" in onto.output
    save_recording(labelled([("walking", "floor", 30)]), tmp_path / "w.npz")
    none = runner.invoke(
        app, ["task", "durations", "card_task", str(tmp_path / "w.npz"), "--out", str(tmp_path / "c.yaml")]
    )
    assert none.exit_code == 2 and "no run of any action" in none.output and not (tmp_path / "c.yaml").exists()

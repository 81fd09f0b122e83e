"""`workmate demo`: one proposed episode against the reactive robot, and its report folder."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from workmate.cli import app


@pytest.fixture(scope="module")
def demo(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    out = tmp_path_factory.mktemp("demo")
    res = CliRunner().invoke(app, ["demo", "--out", str(out)])
    assert res.exit_code == 0, res.output
    return out, res.stdout


def test_demo_writes_its_report_and_says_where(demo: tuple[Path, str]) -> None:
    out, stdout = demo
    for name in ("timeline.png", "posterior.png", "distance.png", "summary.json"):
        assert (out / name).stat().st_size > 0, name
        assert str(out / name) in stdout
    assert "proposed" in stdout and "reactive" in stdout and "faster" in stdout


def test_demo_summary_holds_both_episodes(demo: tuple[Path, str]) -> None:
    s = json.loads((demo[0] / "summary.json").read_text())
    for mode in ("proposed", "reactive"):
        m = s[mode]
        assert m["finished"] and m["deliveries"] == 3 and m["collisions"] == 0
    assert s["reduction_vs_reactive"] == pytest.approx(
        1 - s["proposed"]["completion_time"] / s["reactive"]["completion_time"]
    )
    assert s["decisions"] and all(d["reason"].startswith("proposed:") for d in s["decisions"])


def test_demo_mcap_opens_with_the_reader(demo: tuple[Path, str]) -> None:
    pytest.importorskip("mcap_ros2")
    from workmate.logs import read_mcap

    messages = read_mcap(demo[0] / "episode.mcap")
    topics = {topic for topic, _, _ in messages}
    assert {"/robot/joint_states", "/human/skeleton", "/plan/posterior", "/episode/decisions"} <= topics

"""Tests of the collaborative episode (workmate.episode)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from workmate.episode import Episode, EpisodeConfig, EpisodeResult
from workmate.errors import ConfigError
from workmate.planning import Belief
from workmate.scene import load_scene
from workmate.sim import SUBJECTS, KinectConfig
from workmate.task import load_task
from workmate.task.plans import plan_of

TASK, SCENE = load_task("desktop_assembly"), load_scene("desktop_cell")
RADIUS = np.full(10, 0.08)  # a fixed prediction radius: no calibration in the tests


def episode(mode: str, seed: int = 0, plan: int = 0, **kw: object) -> Episode:
    cfg = EpisodeConfig(mode=mode, time_limit=kw.pop("time_limit", 150.0))  # type: ignore[arg-type]
    return Episode(TASK, SCENE, SUBJECTS[seed % 8], plan, (seed, 9), cfg, radius=RADIUS, **kw)  # type: ignore[arg-type]


@pytest.fixture(scope="module")
def runs() -> dict[str, EpisodeResult]:
    return {mode: episode(mode).run() for mode in ("reactive", "oracle", "proposed")}


def test_every_mode_finishes_the_task_safely(runs: dict[str, EpisodeResult]) -> None:
    for mode, r in runs.items():
        m = r.metrics
        assert m.finished and m.deliveries == 3, mode
        assert m.collisions == 0 and m.min_distance > 0.0, mode
        assert [h.action for h in r.human] == list(TASK.plans[0].human_actions), mode
        assert {s.action for s in r.robot} >= {"R1", "R2", "R3"}, mode
        assert all(s.start <= s.end for s in r.robot), mode


def test_anticipation_pays(runs: dict[str, EpisodeResult]) -> None:
    """Same worker, seed and plan: the oracle robot is no slower than the proposed one, which beats the reactive."""
    t = {mode: r.metrics.completion_time for mode, r in runs.items()}
    assert t["oracle"] <= t["proposed"] + 1.0 < t["reactive"]
    assert runs["proposed"].metrics.waiting_time < runs["reactive"].metrics.waiting_time


def test_recognition_metrics_only_with_a_recognizer(runs: dict[str, EpisodeResult]) -> None:
    m = runs["proposed"].metrics
    assert 0.8 < m.mc_accuracy <= 1.0 and 0.8 < m.pr_accuracy <= 1.0 and 0.0 <= m.action_accuracy <= 1.0
    assert math.isnan(runs["oracle"].metrics.pr_accuracy) and not runs["oracle"].log.recognition


def test_frames_are_used_only_after_they_arrive(runs: dict[str, EpisodeResult]) -> None:
    latency = KinectConfig().latency_s
    rows = runs["proposed"].log.recognition
    assert rows
    assert all(r.used >= r.t + latency - 1e-9 for r in rows)
    assert max(r.used - r.t for r in rows) < latency + 0.2


def test_log_has_a_row_per_step_and_decisions_with_reasons(runs: dict[str, EpisodeResult]) -> None:
    log = runs["proposed"].log
    n = len(log.t)
    assert n == len(log.q) == len(log.u) == len(log.distance) == len(log.safety_mode) == len(log.phase)
    assert np.allclose(np.diff(log.t), 1 / 30)
    assert log.decisions and all(d.reason.startswith("proposed:") for d in log.decisions)
    assert any("start R1" in e for _, e in log.events)
    js = log.to_json()
    assert len(js["t"]) == n and js["decisions"][0]["reason"]


def test_same_seed_same_episode() -> None:
    a, b = episode("oracle", seed=3, plan=2).run(), episode("oracle", seed=3, plan=2).run()
    assert a.metrics == b.metrics
    np.testing.assert_array_equal(np.array(a.log.q), np.array(b.log.q))


def test_a_plan_change_makes_the_robot_recover() -> None:
    """The person starts with the CPU fan (P1) and switches to the system fan first (P3) at once: the oracle robot,
    already on its way to screwdriver A, turns to screwdriver B."""
    r = episode("oracle", seed=1, plan=0, change_plan=(0.5, 2)).run()
    assert r.metrics.recoveries >= 1
    assert any(e.startswith("recover R1") for _, e in r.log.events)
    assert r.metrics.finished and r.metrics.deliveries == 3


def test_interrupted_episode_keeps_its_logs(tmp_path) -> None:  # type: ignore[no-untyped-def]
    pytest.importorskip("mcap_ros2")
    from workmate.logs import read_mcap

    def stop_at_3s(ep: Episode, t: float, xyz: np.ndarray) -> np.ndarray:
        if t >= 3.0:
            raise KeyboardInterrupt
        return xyz

    ep = episode("proposed", perturb=stop_at_3s)
    path = tmp_path / "ep.mcap"
    with pytest.raises(KeyboardInterrupt):
        ep.run(mcap=path)
    assert len(ep.log.t) == 90  # 0 .. 2.967 s
    messages = read_mcap(path)
    topics = {topic for topic, _, _ in messages}
    assert {"/robot/joint_states", "/human/skeleton", "/tf", "/plan/posterior", "/safety/min_distance"} <= topics
    stamps = [t for topic, t, _ in messages if topic == "/robot/joint_states"]
    assert len(stamps) == 90 and max(stamps) == pytest.approx(89 / 30, abs=1e-6)


def test_bad_settings_are_named() -> None:
    with pytest.raises(ConfigError, match="mode"):
        EpisodeConfig(mode="psychic")  # type: ignore[arg-type]
    with pytest.raises(ConfigError, match="time_limit"):
        EpisodeConfig(time_limit=-1.0)
    with pytest.raises(ConfigError, match="threshold"):
        EpisodeConfig(threshold=1.5)
    with pytest.raises(ConfigError, match="plan 9"):
        Episode(TASK, SCENE, SUBJECTS[0], 9, 0)


def test_episode_command_prints_metrics_and_writes_logs(tmp_path) -> None:  # type: ignore[no-untyped-def]
    import json

    from typer.testing import CliRunner

    from workmate.cli import app

    log = tmp_path / "ep.json"
    args = ["episode", "--plan", "P3", "--mode", "oracle", "--no-prediction", "--json", "--log", str(log)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    m = json.loads(res.stdout)
    assert m["finished"] and m["deliveries"] == 3
    doc = json.loads(log.read_text())
    assert doc["plans"][2] == "P3" and len(doc["t"]) == len(doc["distance"]) > 100
    bad = CliRunner().invoke(app, ["episode", "--plan", "P9"])
    assert bad.exit_code == 2 and "P1, P2" in bad.output


def test_loop_faster_than_the_sensor() -> None:
    """A 60 Hz loop on a 30 Hz sensor: each frame still carries the pose of the step it was captured at."""
    cfg = EpisodeConfig(mode="oracle", prediction=False, control_hz=60.0, time_limit=150.0)
    ep = Episode(TASK, SCENE, SUBJECTS[2], 4, (4, 9), cfg)
    r = ep.run()
    assert r.metrics.finished and r.metrics.deliveries == 3 and r.metrics.collisions == 0
    assert np.allclose(np.diff(r.log.t), 1 / 60)
    assert ep._step_at(1.0) == 60


def test_a_recover_during_the_release_lets_the_tool_go_once() -> None:
    """A plan change while the gripper opens at the handover point: the tool is already down there, so the
    delivery completes (not "not grasped, dropped", and the tool is not brought a second time)."""
    ep = episode("oracle", seed=1, plan=0)
    first = TASK.plans[0].robot_actions_from(0, ())[0]
    while not (ep.system.current == first and ep.system.eff.phase == "release"):
        assert ep.step(), "the first delivery never reached its release"
    other = next(p for p in TASK.plans if p.robot_actions_from(0, ())[0] != first)
    told = ep._oracle
    ep._oracle = lambda t: Belief.certain(len(TASK.plans), other.index, 0)  # type: ignore[method-assign]
    for _ in range(3):
        ep.step()
    ep._oracle = told  # type: ignore[method-assign]
    r = ep.run()
    assert not any("dropped" in e for _, e in r.log.events)
    assert [s.action for s in r.robot].count(first) == 1 and r.metrics.deliveries == 3


# -- a task recognized over the lattice -------------------------------------------------------------------------
LATTICE_TASK = dataclasses.replace(TASK, inference="lattice")


def lattice_episode(mode: str, plan: int = 0, seed: int = 0) -> Episode:
    followed = plan_of(LATTICE_TASK, TASK.plans[plan].subtasks)
    cfg = EpisodeConfig(mode=mode, time_limit=150.0)  # type: ignore[arg-type]
    return Episode(LATTICE_TASK, SCENE, SUBJECTS[seed % 8], followed, (seed, 9), cfg, radius=RADIUS)


def test_a_lattice_task_runs_the_whole_loop() -> None:
    """The desktop assembly recognized over the lattice: the proposed robot brings every tool and the task is
    done, its log's posteriors over the candidate next robot actions; told perfect knowledge (Candidates of the
    true plan) the robot does exactly what it does with listed plans."""
    result = lattice_episode("proposed", plan=2).run()
    m = result.metrics
    assert m.finished and m.deliveries == 3 and m.collisions == 0
    assert result.log.plans == ("next R1", "next R2", "next R3", "no more")
    assert all(r.posterior.shape == (4,) and abs(r.posterior.sum() - 1) < 1e-9 for r in result.log.recognition)
    assert m.pr_accuracy > 0.8  # the best candidate is the next robot action the person's plan needs
    assert result.log.decisions and all("next R" in d.reason or "no more" in d.reason for d in result.log.decisions)
    listed = episode("oracle", plan=2).run().metrics
    assert lattice_episode("oracle", plan=2).run().metrics == listed


def test_a_lattice_task_takes_a_plan_not_an_index() -> None:
    with pytest.raises(ConfigError, match="lists no plans; give a Plan"):
        Episode(LATTICE_TASK, SCENE, SUBJECTS[0], 0, 0)
    with pytest.raises(ConfigError, match="causal mode needs them"):
        Episode(LATTICE_TASK, SCENE, SUBJECTS[0], plan_of(LATTICE_TASK, TASK.plans[0].subtasks), 0,
                EpisodeConfig(mode="causal"))  # fmt: skip
    with pytest.raises(ConfigError, match="reactive mode needs them"):
        Episode(LATTICE_TASK, SCENE, SUBJECTS[0], plan_of(LATTICE_TASK, TASK.plans[0].subtasks), 0,
                EpisodeConfig(mode="reactive"))  # fmt: skip
    with pytest.raises(ConfigError, match="plan True given"):
        Episode(TASK, SCENE, SUBJECTS[0], True, 0)  # type: ignore[arg-type]

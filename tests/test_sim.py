"""Simulated human workers (paper Section VI.A-B). The scene is tested in test_scene.py, the Kinect model in
test_sensor.py."""

from __future__ import annotations

import dataclasses
import functools
from importlib import resources
from typing import Any

import numpy as np
import pytest
import yaml

from workmate.errors import ConfigError
from workmate.perception.frame import JOINTS, PoseFrame
from workmate.scene import SceneFileError, load_scene
from workmate.sim import SUBJECTS, Subject, WorkerTrial, simulate_worker, subject_by_name
from workmate.task import Plan, Task, load_task, task_from_dict

TASK = load_task("desktop_assembly")
SCENE = load_scene("desktop_cell")
P1, P6 = TASK.plans[0], TASK.plans[5]
S1 = SUBJECTS[0]


def _task_dict() -> dict[str, Any]:
    text = resources.files("workmate.task").joinpath("builtin", "desktop_assembly.yaml").read_text(encoding="utf-8")
    data = yaml.safe_load(text)
    assert isinstance(data, dict)
    return data


@functools.cache
def _trial(subject: str, plan: int) -> WorkerTrial:
    """One trial per subject and plan, each with its own seed."""
    seed = 100 * int(subject[1:]) + plan
    return simulate_worker(TASK, TASK.plans[plan], SCENE, subject_by_name(subject), seed)


ALL = [(s.name, p) for s in SUBJECTS for p in range(len(TASK.plans))]


def _dominant_hz(x: np.ndarray, rate: float) -> float:
    x = x - x.mean()
    spec = np.abs(np.fft.rfft(x * np.hanning(len(x))))
    freqs = np.fft.rfftfreq(len(x), 1.0 / rate)
    spec[freqs < 0.4] = 0.0  # ignore the slow drift
    return float(freqs[int(np.argmax(spec))])


# -- subjects --------------------------------------------------------------------------------------------


def test_builtin_subjects_differ_within_anthropometric_ranges() -> None:
    assert [s.name for s in SUBJECTS] == [f"S{i}" for i in range(1, 9)]
    for s in SUBJECTS:
        assert 0.8 <= s.duration_factor <= 1.3
        assert 0.28 <= s.upper_arm <= 0.34 and 0.24 <= s.forearm <= 0.29
        assert 1.25 <= s.shoulder_height <= 1.55
        assert 0 < s.noise <= 0.01
    for fld in ("duration_factor", "amplitude", "elbow_swivel", "path_curvature", "noise"):
        assert len({getattr(s, fld) for s in SUBJECTS}) >= 6, fld
    assert subject_by_name("S3") is SUBJECTS[2]
    with pytest.raises(ConfigError, match="S1, S2"):
        subject_by_name("S9")


@pytest.mark.parametrize(
    "kwargs", [{"upper_arm": 1.0}, {"duration_factor": 0.0}, {"noise": -0.1}, {"amplitude": float("nan")}]
)
def test_subject_validation(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError, match=next(iter(kwargs))):
        Subject("X", **kwargs)


# -- workers ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("subject", "plan"), ALL)
def test_every_subject_does_every_plan(subject: str, plan: int) -> None:
    tr = _trial(subject, plan)
    p = TASK.plans[plan]
    n = len(tr)
    assert tr.joints == JOINTS and tr.xyz.shape == (n, len(JOINTS), 3)
    assert np.isfinite(tr.xyz).all()
    assert all(np.isfinite(v).all() and v.shape == (n, 3) for v in tr.object_positions.values())
    assert set(tr.object_positions) >= set(TASK.objects)
    assert tr.t[0] == 0.0 and np.allclose(np.diff(tr.t), 1 / 120)
    assert tr.duration == pytest.approx(tr.t[-1], abs=1 / 120)
    assert tr.actions_followed == p.human_actions and tr.plans == (p,) and tr.switch_step is None
    # labels: each step's samples in order, with the step's action
    assert (np.diff(tr.step) >= 0).all() and set(tr.step) == set(range(len(p.steps)))
    for k, st in enumerate(p.steps):
        a = TASK.actions[st.action]
        m = tr.step == k
        assert (tr.action[m] == a.name).all() and (tr.motion[m] == a.motion).all() and (tr.object[m] == a.object).all()
        assert tr.t[m][0] >= tr.timings[k].start - 1e-9 and tr.t[m][-1] <= tr.timings[k].end + 1e-9
    assert not tr.waiting.any()  # the robot is ready at once by default
    # the person stays at the table; the left hand rests on it; the right wrist stays above it
    table = SCENE.table.height
    base = tr.joint("spine_base")
    assert np.abs(base[:, :2] - base[0, :2]).max() < 0.04
    assert (tr.joint("wrist_right")[:, 2] > table).all()
    assert (np.abs(tr.joint("wrist_left")[:, 2] - (table + 0.05)) < 0.04).all()
    assert (tr.joint("head")[:, 2] > tr.joint("spine_shoulder")[:, 2]).all()
    # fetched parts end up in the working area, at their place
    for part in ("cpu_fan", "system_fan"):
        assert np.linalg.norm(tr.object_positions[part][-1] - SCENE.placement(part)) < 0.05


@pytest.mark.parametrize(("subject", "plan"), ALL)
def test_bone_lengths_are_constant(subject: str, plan: int) -> None:
    tr = _trial(subject, plan)
    s = subject_by_name(subject)
    for side in ("right", "left"):
        upper = np.linalg.norm(tr.joint(f"elbow_{side}") - tr.joint(f"shoulder_{side}"), axis=1)
        fore = np.linalg.norm(tr.joint(f"wrist_{side}") - tr.joint(f"elbow_{side}"), axis=1)
        assert np.abs(upper - s.upper_arm).max() < 1e-9
        assert np.abs(fore - s.forearm).max() < 1e-9
    for j in ("hand_right", "hand_tip_right", "thumb_right"):
        d = np.linalg.norm(tr.joint(j) - tr.joint("wrist_right"), axis=1)
        assert d.max() < s.hand_length + 1e-9 and d.min() > 0.03


@pytest.mark.parametrize(("subject", "plan"), ALL[::5])
def test_fetching_reaches_the_part_then_carries_it(subject: str, plan: int) -> None:
    tr = _trial(subject, plan)
    hand, wrist = tr.joint("hand_right"), tr.joint("wrist_right")
    fetches = [k for k, st in enumerate(tr.steps) if TASK.actions[st.action].motion == "fetching"]
    assert len(fetches) == 2
    for k in fetches:
        tm = tr.timings[k]
        part = TASK.actions[tr.steps[k].action].object
        pos = tr.object_positions[part]
        assert tm.arrival is not None and tm.grasp is not None and tm.start < tm.arrival < tm.grasp < tm.end
        i = int(np.argmin(np.abs(tr.t - tm.arrival)))
        assert np.linalg.norm(hand[i] - pos[i]) < 0.05  # the hand is at the part
        assert np.allclose(pos[: i + 1], SCENE.object_positions[part])  # still where it was
        held = (tr.t >= tm.grasp) & (tr.t <= tm.end)
        rel = pos[held] - wrist[held]
        assert np.abs(rel - rel[0]).max() < 1e-12  # it moves with the hand
        assert np.linalg.norm(pos[held][-1] - pos[held][0]) > 0.15  # ... to the working area
        after = tr.t > tm.end
        assert np.abs(pos[after] - pos[held][-1]).max() == 0.0  # and stays there


def test_receiving_waits_until_the_robot_is_ready() -> None:
    calls: list[tuple[str, float]] = []

    def ready(tool: str, t_arrival: float) -> float:
        calls.append((tool, t_arrival))
        return t_arrival + 2.5 if tool == "screwdriver_b" else t_arrival - 1.0

    base = simulate_worker(TASK, P1, SCENE, S1, 7)
    tr = simulate_worker(TASK, P1, SCENE, S1, 7, robot_ready=ready)
    assert [c[0] for c in calls] == ["screwdriver_a", "screwdriver_b", "scissors"]
    k = tr.actions_followed.index("H5")
    tm = tr.timings[k]
    assert calls[1][1] == tm.arrival and tm.ready == pytest.approx(tm.arrival + 2.5)
    assert tr.duration - base.duration == pytest.approx(2.5, abs=1e-9)  # same draws, plus the wait
    w = tr.waiting
    assert w.any() and (tr.step[w] == k).all()
    assert tr.t[w][0] == pytest.approx(tm.arrival, abs=1 / 120) and tr.t[w][-1] == pytest.approx(tm.ready, abs=1 / 120)
    assert tm.grasp > tm.ready
    wrist = tr.joint("wrist_right")[w]
    assert np.linalg.norm(wrist - wrist.mean(axis=0), axis=1).max() < 0.03  # the hand waits at the handover
    tool = tr.object_positions["screwdriver_b"]
    assert np.allclose(tool[tr.t < tm.ready - 1e-9], SCENE.object_positions["screwdriver_b"])
    at_handover = (tr.t >= tm.ready) & (tr.t < tm.grasp)
    assert at_handover.any() and np.allclose(tool[at_handover], SCENE.handover)
    hand = tr.joint("hand_right")
    # the palm centre within about a hand's length of the tool (6.4 cm here: the far handover point is taken
    # with the arm outstretched and the trunk leaning)
    assert np.linalg.norm(hand[at_handover][-1] - SCENE.handover) < 0.08
    # a tool ready before the person arrives: no wait
    ka = tr.actions_followed.index("H2")
    assert tr.timings[ka].end - tr.timings[ka].start == pytest.approx(base.timings[ka].end - base.timings[ka].start)
    # the tool stays in the hand through the step that uses it, then stays put
    k_use = k + 1
    assert tr.steps[k_use].action == "H6"
    held = (tr.t >= tm.grasp) & (tr.t <= tr.timings[k_use].end)
    rel = tool[held] - tr.joint("wrist_right")[held]
    assert np.abs(rel - rel[0]).max() < 1e-12
    assert np.abs(tool[tr.t > tr.timings[k_use].end] - tool[held][-1]).max() == 0.0


def test_wait_before_reach_keeps_the_hand_away_until_the_tool_is_there() -> None:
    """With ``wait_before_reach`` the person waits where the last step left them and starts the reach when the
    tool is ready; the hand is at the handover point only after that."""
    t_ready: dict[str, float] = {}

    def ready(tool: str, t_arrival: float) -> float:
        t_ready[tool] = t_arrival + 2.5 if tool == "screwdriver_b" else t_arrival - 5.0
        return t_ready[tool]

    base = simulate_worker(TASK, P1, SCENE, S1, 7)
    tr = simulate_worker(TASK, P1, SCENE, S1, 7, robot_ready=ready, wait_before_reach=True)
    k = tr.actions_followed.index("H5")
    tm, tb = tr.timings[k], base.timings[k]
    wait = t_ready["screwdriver_b"] - tm.start
    assert wait > 2.5 and tm.ready == pytest.approx(t_ready["screwdriver_b"])
    assert tm.arrival - tm.ready == pytest.approx(tb.arrival - tb.start)  # the reach starts at the ready time
    ka = tr.actions_followed.index("H2")  # a tool ready early: no wait
    assert tr.timings[ka].end - tr.timings[ka].start == pytest.approx(base.timings[ka].end - base.timings[ka].start)
    assert tr.duration - base.duration == pytest.approx(wait, abs=1e-9)
    w = tr.waiting
    assert w.any() and (tr.step[w] == k).all()
    assert tr.t[w][0] == pytest.approx(tm.start, abs=1 / 120) and tr.t[w][-1] == pytest.approx(tm.ready, abs=1 / 120)
    d = np.linalg.norm(tr.joint("hand_right") - SCENE.handover, axis=1)
    assert d[w].min() > 0.15  # waiting away from the handover point
    assert d[(tr.t >= tm.arrival) & (tr.t <= tm.grasp)].min() < 0.08  # and there once the tool is (as above)


def test_robot_ready_must_be_finite() -> None:
    with pytest.raises(ConfigError, match="finite"):
        simulate_worker(TASK, P1, SCENE, S1, 0, robot_ready=lambda tool, t: float("nan"))


def test_durations_scale_with_the_subject() -> None:
    slow = dataclasses.replace(S1, duration_factor=2.0)
    a = simulate_worker(TASK, P1, SCENE, S1, 3)
    b = simulate_worker(TASK, P1, SCENE, slow, 3)
    da = np.array([tm.end - tm.start for tm in a.timings])
    db = np.array([tm.end - tm.start for tm in b.timings])
    assert np.allclose(db, 2.0 * da, rtol=1e-12)
    assert b.duration == pytest.approx(2.0 * a.duration)
    # across the built-in subjects: the per-step factor is log-normal, sigma 0.15, median 1
    logs = []
    for name, p in ALL:
        tr = _trial(name, p)
        s = subject_by_name(name)
        for st, tm in zip(tr.steps, tr.timings, strict=True):
            nominal = TASK.actions[st.action].duration
            assert nominal is not None
            logs.append(np.log((tm.end - tm.start) / (nominal * s.duration_factor)))
    assert abs(np.mean(logs)) < 0.03 and np.std(logs) == pytest.approx(0.15, rel=0.12)
    fast = np.mean([_trial("S6", p).duration for p in range(6)])
    slowest = np.mean([_trial("S5", p).duration for p in range(6)])
    assert slowest / fast == pytest.approx(1.3 / 0.8, rel=0.15)


def test_change_plan_follows_the_rest_of_the_new_plan() -> None:
    plain = simulate_worker(TASK, P1, SCENE, S1, 11)
    tr = simulate_worker(TASK, P1, SCENE, S1, 11, change_plan=(1.0, P6))
    # H1 is in progress at t = 1 s: it is finished, then P6's steps not done yet
    assert tr.actions_followed == ("H1", "H7", "H8", "H9", "H4", "H5", "H6", "H2", "H3")
    assert tr.switch_step == 1 and tr.plans == (P1, P6)
    assert tr.timings[0] == plain.timings[0]
    assert tuple(np.unique(tr.action[tr.step == 1])) == ("H7",)
    # the switch waits for the first step start at or after t_switch
    t2 = plain.timings[2].start
    late = simulate_worker(TASK, P1, SCENE, S1, 11, change_plan=(t2 - 0.01, P6))
    assert late.switch_step == 2 and late.actions_followed[:2] == ("H1", "H2")
    assert late.actions_followed[2:] == ("H7", "H8", "H9", "H4", "H5", "H6", "H3")
    exact = simulate_worker(TASK, P1, SCENE, S1, 11, change_plan=(t2, P6))
    assert exact.switch_step == 2
    # from the start, and never
    first = simulate_worker(TASK, P1, SCENE, S1, 11, change_plan=(0.0, P6))
    assert first.actions_followed == P6.human_actions and first.switch_step == 0
    never = simulate_worker(TASK, P1, SCENE, S1, 11, change_plan=(1e6, P6))
    assert never.actions_followed == P1.human_actions and never.switch_step is None and never.plans == (P1,)
    assert np.array_equal(never.xyz, plain.xyz)


def test_motion_patterns() -> None:
    tr = _trial("S1", 0)
    rate = tr.rate_hz
    wrist, tip, thumb = tr.joint("wrist_right"), tr.joint("hand_tip_right"), tr.joint("thumb_right")
    for k, st in enumerate(tr.steps):
        motion = TASK.actions[st.action].motion
        tm = tr.timings[k]
        inner = (tr.t > tm.start + 0.3 * (tm.end - tm.start)) & (tr.t < tm.end - 0.5)
        if motion == "screwing":  # the wrist turns: fingertips circle the forearm at 1.5-2 Hz
            hz = _dominant_hz((tip - wrist)[inner, 0], rate)
            assert 1.4 <= hz <= 2.2, hz
        elif motion == "taping":  # wrapping strokes about 1 Hz
            hz = _dominant_hz(wrist[inner, 2], rate)
            assert 0.7 <= hz <= 1.3, hz
        elif motion == "cutting":  # scissor strokes, about 3 Hz
            hz = _dominant_hz(np.linalg.norm(tip[inner] - thumb[inner], axis=1), rate)
            assert 2.5 <= hz <= 3.6, hz
    # speeds: in screwing and cutting the fingers move while the wrist stays; in fetching the whole hand moves
    speed = {
        j: np.linalg.norm(np.gradient(tr.joint(j), 1 / rate, axis=0), axis=1) for j in ("wrist_right", "hand_tip_right")
    }
    ratio = {
        m: float(np.median(speed["hand_tip_right"][tr.motion == m]) / np.median(speed["wrist_right"][tr.motion == m]))
        for m in ("fetching", "screwing", "cutting")
    }
    assert ratio["screwing"] > 2.5 and ratio["cutting"] > 2.5 and ratio["fetching"] < 2.0, ratio


def test_same_seed_same_trial() -> None:
    a = simulate_worker(TASK, P1, SCENE, SUBJECTS[3], 42)
    b = simulate_worker(TASK, P1, SCENE, SUBJECTS[3], np.random.default_rng(42))
    c = simulate_worker(TASK, P1, SCENE, SUBJECTS[3], 43)
    assert a.xyz.tobytes() == b.xyz.tobytes() and a.t.tobytes() == b.t.tobytes()
    assert all(a.object_positions[k].tobytes() == b.object_positions[k].tobytes() for k in a.object_positions)
    assert a.timings == b.timings
    assert a.xyz.shape != c.xyz.shape or not np.array_equal(a.xyz, c.xyz)


def test_pose_frame_is_the_ground_truth() -> None:
    tr = _trial("S2", 1)
    f = tr.pose_frame(100)
    assert isinstance(f, PoseFrame) and f.t == tr.t[100] and f.joints == JOINTS
    assert f.valid.all() and np.array_equal(f.xyz, tr.xyz[100])
    w = f.position("wrist_right")
    assert w is not None and np.array_equal(w, tr.joint("wrist_right")[100])


def test_simulate_worker_rejects_bad_input() -> None:
    card = load_task("card_task")
    with pytest.raises(ConfigError, match="does not have"):
        simulate_worker(TASK, card.plans[0], SCENE, S1, 0)
    with pytest.raises(ConfigError, match="rate_hz"):
        simulate_worker(TASK, P1, SCENE, S1, 0, rate_hz=0.0)
    with pytest.raises(ConfigError, match="Plan"):
        simulate_worker(TASK, "P1", SCENE, S1, 0)  # type: ignore[arg-type]
    with pytest.raises(SceneFileError, match="card"):
        simulate_worker(card, card.plans[0], SCENE, S1, 0)
    data = _task_dict()
    del data["actions"]["H1"]["duration"]
    no_duration: Task = task_from_dict(data)
    with pytest.raises(ConfigError, match="H1.*no nominal duration"):
        simulate_worker(no_duration, no_duration.plans[0], SCENE, S1, 0)
    data = _task_dict()
    data["motions"] = ["gluing" if m == "taping" else m for m in data["motions"]]
    data["actions"]["H7"]["motion"] = "gluing"
    gluing = task_from_dict(data)
    plan: Plan = gluing.plans[4]  # starts with taping the cables
    with pytest.raises(ConfigError, match="gluing.*allowed motions: fetching"):
        simulate_worker(gluing, plan, SCENE, S1, 0)

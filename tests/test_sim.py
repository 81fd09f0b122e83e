"""Simulation: the scene file, simulated workers (paper Section VI.A-B), the Kinect V2 model."""

from __future__ import annotations

import dataclasses
import functools
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from workmate.errors import ConfigError, WorkmateError
from workmate.perception.frame import FINGER_JOINTS, JOINTS, PoseFrame
from workmate.scene import BUILTIN_SCENES, Scene, SceneFileError, load_scene, scene_from_dict
from workmate.sim import SUBJECTS, KinectConfig, Subject, WorkerTrial, sense, simulate_worker, subject_by_name
from workmate.task import Plan, Task, load_task, task_from_dict

TASK = load_task("desktop_assembly")
SCENE = load_scene("desktop_cell")
P1, P6 = TASK.plans[0], TASK.plans[5]
S1 = SUBJECTS[0]


def _builtin_scene_dict() -> dict[str, Any]:
    text = resources.files("workmate.scene").joinpath("builtin", "desktop_cell.yaml").read_text(encoding="utf-8")
    data = yaml.safe_load(text)
    assert isinstance(data, dict)
    return data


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


# -- scene -----------------------------------------------------------------------------------------------


def test_builtin_scene_covers_the_desktop_task() -> None:
    assert BUILTIN_SCENES == ("desktop_cell",)
    assert SCENE.name == "desktop_cell"
    SCENE.check_task(TASK)  # no error
    assert SCENE.missing_objects(TASK) == ()
    pos = SCENE.object_positions
    assert set(pos) == set(TASK.objects)
    for name, p in pos.items():
        assert p.shape == (3,)
        assert SCENE.table.contains_xy(p), name
        assert p[2] >= SCENE.table.height
    # the layout the paper describes: parts on the worker's side, tools near the robot
    base = SCENE.robot_base
    for tool in ("screwdriver_a", "screwdriver_b", "scissors"):
        assert SCENE.objects[tool].area == "tools"
        assert np.hypot(*(pos[tool] - base)[:2]) < np.hypot(*(pos[tool] - SCENE.human_base)[:2])
    for part in ("cpu_fan", "system_fan"):
        assert SCENE.objects[part].area == "parts"
        assert np.hypot(*(pos[part] - base)[:2]) > np.hypot(*(pos[part] - SCENE.human_base)[:2])
    assert SCENE.robot_reach == pytest.approx(0.911)
    assert np.allclose(SCENE.human_facing, [0, 1, 0]) and np.allclose(SCENE.human_right, [1, 0, 0])


def test_object_positions_are_copies() -> None:
    pos = SCENE.object_positions
    pos["cpu_fan"][:] = 99.0
    assert SCENE.object_positions["cpu_fan"][0] != 99.0
    with pytest.raises(ValueError):
        SCENE.objects["cpu_fan"].position[0] = 1.0  # read-only


def test_check_task_names_the_missing_objects() -> None:
    card = load_task("card_task")
    with pytest.raises(SceneFileError) as e:
        SCENE.check_task(card)
    msg = str(e.value)
    assert "<builtin:desktop_cell>" in msg and "card" in msg and "glue_stick" in msg and "card_task" in msg
    assert "cpu_fan" in msg  # what it does place
    assert isinstance(e.value, WorkmateError) and isinstance(e.value, ValueError)
    assert SCENE.missing_objects(card)[0] == "card"


def test_load_scene_from_a_path(tmp_path: Path) -> None:
    data = _builtin_scene_dict()
    data["name"] = "moved"
    data["objects"]["cpu_fan"]["position"] = [0.30, 0.12, 0.935]
    path = tmp_path / "cell.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    scene = load_scene(path)
    assert scene.name == "moved" and scene.source == str(path)
    assert np.allclose(scene.object_positions["cpu_fan"], [0.30, 0.12, 0.935])
    assert np.allclose(scene.placement("cpu_fan"), SCENE.placement("cpu_fan"))


def _set(path: str, value: Any) -> Any:
    def mutate(d: dict[str, Any]) -> None:
        *keys, last = path.split(".")
        for k in keys:
            d = d[k]
        if value is _DELETE:
            del d[last]
        else:
            d[last] = value

    return mutate


_DELETE = object()

BAD_SCENES = [
    # (mutation, field named in the message, words of the message)
    (_set("tabel", {"height": 0.9}), "tabel", ["unknown field", "allowed fields", "table"]),
    (_set("objects.cpu_fan.postion", [0, 0.1, 0.9]), "objects.cpu_fan.postion", ["unknown field", "position"]),
    (_set("handover", _DELETE), "handover", ["required field", "missing"]),
    (_set("objects.cpu_fan.position", [0.1, 0.2]), "objects.cpu_fan.position", ["3 numbers"]),
    (_set("table.x", [0.1, 0.2, 0.3]), "table.x", ["2 numbers"]),
    (_set("objects.cpu_fan.area", "shelf"), "objects.cpu_fan.area", ["shelf", "parts, tools, work"]),
    (_set("table.height", "high"), "table.height", ["number"]),
    (_set("objects.cpu_fan.position", [2.0, 0.1, 0.935]), "objects.cpu_fan.position", ["off the table", "x in"]),
    (_set("objects.cpu_fan.place", [0.0, 0.2, 0.5]), "objects.cpu_fan.place", ["below the table top"]),
    (_set("objects.scissors.position", [-0.60, 0.0, 0.905]), "objects.scissors.position", ["reach", "0.911"]),
    (_set("handover", [0.0, 0.3, 0.8]), "handover", ["above the table top"]),
    (_set("human.base", [0.0, 0.4, 0.0]), "human.base", ["under the table"]),
    (_set("human.facing", [0.0, 0.0]), "human.facing", ["non-zero"]),
    (_set("robot.reach", -1.0), "robot.reach", ["positive"]),
    (_set("table.y", [0.8, 0.0]), "table.y", ["min < max"]),
    (_set("objects", {}), "objects", ["no objects"]),
]


@pytest.mark.parametrize(("mutate", "fld", "words"), BAD_SCENES, ids=[b[1] + ":" + b[2][0] for b in BAD_SCENES])
def test_scene_file_errors_name_file_field_and_choices(tmp_path: Path, mutate: Any, fld: str, words: list[str]) -> None:
    data = _builtin_scene_dict()
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(SceneFileError) as e:
        load_scene(path)
    assert e.value.source == str(path)
    assert e.value.field == fld, str(e.value)
    for w in words:
        assert w in str(e.value), str(e.value)


def test_scene_file_errors_for_unreadable_files(tmp_path: Path) -> None:
    with pytest.raises(SceneFileError, match="no such scene file.*desktop_cell"):
        load_scene(tmp_path / "absent.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: [unclosed\n", encoding="utf-8")
    with pytest.raises(SceneFileError, match=r"\(yaml\).*not valid YAML") as e:
        load_scene(bad)
    assert str(bad) in str(e.value)
    bad.write_text("name: a\nname: b\n", encoding="utf-8")
    with pytest.raises(SceneFileError, match="duplicate key 'name'"):
        load_scene(bad)
    bad.write_bytes(b"name: \xff\xfe\n")
    with pytest.raises(SceneFileError, match="not UTF-8"):
        load_scene(bad)
    bad.write_text("- a list\n", encoding="utf-8")
    with pytest.raises(SceneFileError, match="expected a mapping"):
        load_scene(bad)


def test_scene_checks_hold_for_scenes_built_in_python() -> None:
    data = _builtin_scene_dict()
    scene_from_dict(data)  # fine
    with pytest.raises(SceneFileError, match="differs from the object's name"):
        Scene(
            name="x",
            table=SCENE.table,
            working_area=SCENE.working_area,
            handover=SCENE.handover,
            robot_base=SCENE.robot_base,
            robot_reach=SCENE.robot_reach,
            human_base=SCENE.human_base,
            human_facing=np.array([0.0, 1.0]),
            objects={"a": dataclasses.replace(SCENE.objects["cpu_fan"])},
        )
    with pytest.raises(SceneFileError, match=r"desktop_cell>: robot\.base: expected 3 numbers"):
        dataclasses.replace(SCENE, robot_base=np.zeros(2))
    with pytest.raises(SceneFileError, match=r"objects\.x\.position: expected 3 numbers"):
        dataclasses.replace(SCENE.objects["cpu_fan"], name="x", position=[1.0])
    turned = dataclasses.replace(SCENE, human_facing=np.array([2.0, 0.0]), human_base=np.array([-0.8, 0.4, 0.0]))
    assert np.allclose(turned.human_facing, [1, 0, 0]) and np.allclose(turned.human_right, [0, -1, 0])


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


# -- sensor ----------------------------------------------------------------------------------------------

NO_LOSS = KinectConfig(frame_drop_prob=0.0, finger_dropout_prob=0.0)


def test_sensor_rate_latency_and_labels() -> None:
    tr = _trial("S1", 0)
    sensed = sense(tr, None, 1)
    cfg = KinectConfig()
    assert sensed.config == cfg and cfg.rate_hz == 30.0 and cfg.latency_s == 0.06
    assert sensed.t[0] == 0.0 and np.allclose(np.diff(sensed.t), 1 / 30) and sensed.t[-1] <= tr.t[-1]
    assert tr.t[-1] - sensed.t[-1] < 1 / 30
    assert np.allclose(sensed.arrival_t - sensed.t, 0.06)
    # 120 Hz trial, 30 Hz sensor: every fourth sample
    i = np.arange(len(sensed)) * 4
    assert np.array_equal(sensed.true_xyz, tr.xyz[i])
    assert np.array_equal(sensed.step, tr.step[i]) and np.array_equal(sensed.motion, tr.motion[i])
    assert np.array_equal(sensed.object, tr.object[i]) and np.array_equal(sensed.action, tr.action[i])
    assert np.array_equal(sensed.waiting, tr.waiting[i])
    assert all(np.array_equal(sensed.object_positions[k], v[i]) for k, v in tr.object_positions.items())


def test_sensor_interpolates_between_samples() -> None:
    tr = simulate_worker(TASK, P1, SCENE, S1, 5, rate_hz=100.0)
    sensed = sense(tr, NO_LOSS, 0)
    j = JOINTS.index("wrist_right")
    for axis in range(3):
        assert np.allclose(sensed.true_xyz[:, j, axis], np.interp(sensed.t, tr.t, tr.xyz[:, j, axis]), atol=1e-12)
    k = np.searchsorted(tr.t, sensed.t + 1e-9, side="right") - 1
    assert np.array_equal(sensed.step, tr.step[k])


def test_sensor_noise_level() -> None:
    tr = _trial("S1", 0)
    cfg = dataclasses.replace(NO_LOSS, noise_std=0.012, finger_noise_std=0.03)
    sensed = sense(tr, cfg, 2)
    assert sensed.valid.all()
    err = sensed.xyz - sensed.true_xyz
    finger = np.array([j in FINGER_JOINTS for j in JOINTS])
    assert np.std(err[:, ~finger]) == pytest.approx(0.012, rel=0.03)
    assert np.std(err[:, finger]) == pytest.approx(0.03, rel=0.05)
    assert abs(np.mean(err)) < 0.001
    quiet = sense(tr, dataclasses.replace(cfg, noise_std=0.0, finger_noise_std=0.0), 2)
    assert np.array_equal(quiet.xyz, quiet.true_xyz)


def test_sensor_drop_rates() -> None:
    tr = _trial("S1", 0)
    cfg = KinectConfig(frame_drop_prob=0.2, finger_dropout_prob=0.3, joint_dropout_prob=0.1)
    sensed = sense(tr, cfg, 3)
    n = len(sensed)
    assert sensed.dropped.mean() == pytest.approx(0.2, abs=4 * np.sqrt(0.2 * 0.8 / n))
    assert not sensed.valid[sensed.dropped].any() and np.isnan(sensed.xyz[sensed.dropped]).all()
    kept = sensed.valid[~sensed.dropped]
    finger = np.array([j in FINGER_JOINTS for j in JOINTS])
    m_f, m_o = kept[:, finger].size, kept[:, ~finger].size
    assert 1 - kept[:, finger].mean() == pytest.approx(0.3, abs=4 * np.sqrt(0.3 * 0.7 / m_f))
    assert 1 - kept[:, ~finger].mean() == pytest.approx(0.1, abs=4 * np.sqrt(0.1 * 0.9 / m_o))
    assert np.array_equal(np.isnan(sensed.xyz).any(axis=2), ~sensed.valid)
    frames = list(sensed.frames())
    assert len(frames) == n - sensed.dropped.sum()
    assert len(list(sensed.frames(include_dropped=True))) == n
    k = int(np.flatnonzero(~sensed.dropped)[0])
    f = sensed.pose_frame(k)
    assert f.t == sensed.t[k] and np.array_equal(f.valid, sensed.valid[k])
    default = sense(tr, None, 3)
    assert 0 < default.dropped.mean() < 0.05  # the default: a small frame-drop rate


def test_sensor_is_deterministic() -> None:
    tr = _trial("S4", 2)
    a = sense(tr, None, 9)
    b = sense(tr, None, np.random.default_rng(9))
    c = sense(tr, None, 10)
    assert a.xyz.tobytes() == b.xyz.tobytes() and np.array_equal(a.valid, b.valid)
    assert np.array_equal(a.dropped, b.dropped)
    assert not np.array_equal(a.xyz, c.xyz, equal_nan=True)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rate_hz": 0.0},
        {"noise_std": -0.01},
        {"latency_s": float("inf")},
        {"frame_drop_prob": 1.0},
        {"finger_dropout_prob": -0.1},
        {"joint_dropout_prob": True},
    ],
)
def test_kinect_config_validation(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigError, match=next(iter(kwargs))):
        KinectConfig(**kwargs)

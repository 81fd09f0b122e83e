"""Smoke tests of the H1 safety experiment (tiny scale)."""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest

from workmate.experiments import safety as S
from workmate.scene import load_scene
from workmate.sim import SUBJECTS, KinectConfig
from workmate.task import load_task


@pytest.fixture(scope="module")
def tiny() -> S.SafetyResult:
    return S.run_safety(S.SafetyConfig(trials=1, aggressive_trials=1, prediction_radius=0.05))


@pytest.fixture(scope="module")
def setup() -> tuple:
    return load_task("desktop_assembly"), load_scene("desktop_cell")


def _trial(setup: tuple, **kw: bool) -> tuple:
    task, scene = setup
    return S.run_trial(task, scene, SUBJECTS[1], 1, (3, 1, 0), radius=np.full(10, 0.05), kinect=KinectConfig(), **kw)


def test_summary_is_the_trials_own_numbers(tiny: S.SafetyResult) -> None:
    """One trial per condition: the summary is that trial's numbers, its spread 0; a collision is a contact."""
    js = tiny.to_json()
    assert len(tiny.trials) == 4
    for worker, aggressive in (("normal", False), ("aggressive", True)):
        for cond, on in (("tp_on", True), ("tp_off", False)):
            (r,) = [r for r in tiny.trials if r.aggressive == aggressive and r.prediction == on]
            s = js[worker][cond]
            assert s["trials"] == 1
            assert s["collisions"] == int(r.collision)
            assert r.collision == (r.min_distance <= 0.0)  # collision: some capsule pair at distance <= 0
            assert s["min_distance_mean"] == r.min_distance and s["min_distance_std"] == 0.0
            assert s["projected_time_mean"] == r.projected_time and s["stopped_time_mean"] == r.stopped_time
            assert 0.0 <= r.stopped_time <= r.duration  # times the controller acted lie within the trial
            assert (r.lunge_start is not None) == aggressive
    # H1's claim for a normal worker: no contact, with or without prediction
    assert js["normal"]["tp_on"]["collisions"] == js["normal"]["tp_off"]["collisions"] == 0
    assert js["prediction_radius"] == [0.05] * 10 and js["config"]["trials"] == 1


def test_report_files(tiny: S.SafetyResult, tmp_path) -> None:
    path = S.write_report(tiny, tmp_path)
    saved = json.loads(path.read_text())
    assert saved["normal"] == tiny.to_json()["normal"] and saved["aggressive"] == tiny.to_json()["aggressive"]
    assert [t["subject"] for t in saved["trials"]] == [r.subject for r in tiny.trials]
    png = (tmp_path / "safety_distance.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", png[16:24])  # the IHDR chunk
    assert (width, height) == (840, 420)  # 7 x 3.5 in at 120 dpi
    table = S.format_table(tiny)
    n = tiny.summary["normal"]["tp_on"]
    assert f"{n.min_distance_mean:>7.3f} ± {0.0:<5.3f}" in table
    assert table.count("tp_on") == 2 and table.count("tp_off") == 2


def test_normal_trial_no_collision(setup: tuple) -> None:
    res, _, ep = _trial(setup, prediction=False, aggressive=False)
    assert not res.collision and res.min_distance > 0.0
    assert res.handovers == 3 and res.duration < S.TIME_LIMIT  # every tool delivered, the task finished
    assert ep.worker.finished(ep.t)


def test_aggressive_trial_lunges_at_the_robot(setup: tuple) -> None:
    res, _, ep = _trial(setup, prediction=True, aggressive=True)
    assert res.lunge_start is not None and res.lunge_speed is not None
    # the trial ends 3 s after the lunge (at most), and the hand came closer than in the normal trial
    assert res.duration <= res.lunge_start + S.LUNGE_DURATION[1] + 3.0 + 1e-6
    normal, _, _ = _trial(setup, prediction=True, aggressive=False)
    k = int(round(res.lunge_start * 30))
    assert min(ep.log.distance[k:]) < min(normal.min_distance, 1.0)


def test_same_seed_same_numbers(setup: tuple) -> None:
    a, _, _ = _trial(setup, prediction=True, aggressive=True)
    b, _, _ = _trial(setup, prediction=True, aggressive=True)
    assert a == b

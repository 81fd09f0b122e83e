"""Smoke tests of the H1 safety experiment (tiny scale)."""

from __future__ import annotations

import math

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


def test_json_shape_and_finite(tiny: S.SafetyResult, tmp_path) -> None:
    js = tiny.to_json()
    for worker in ("normal", "aggressive"):
        for cond in ("tp_on", "tp_off"):
            s = js[worker][cond]
            assert s["trials"] == 1
            assert 0 <= s["collisions"] <= 1
            assert math.isfinite(s["min_distance_mean"]) and math.isfinite(s["min_distance_std"])
    assert (S.write_report(tiny, tmp_path)).exists()
    assert (tmp_path / "safety_distance.png").stat().st_size > 0
    assert "tp_on" in S.format_table(tiny)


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

"""The Kinect V2 model (workmate.sim.sensor): rate, latency, interpolation, noise statistics, losses, determinism."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest
from scipy import stats

from workmate.errors import ConfigError
from workmate.perception.frame import FINGER_JOINTS, JOINTS, PoseFrame
from workmate.scene import load_scene
from workmate.sim import SUBJECTS, KinectConfig, WorkerTrial, sense, simulate_worker
from workmate.task import load_task

TASK = load_task("desktop_assembly")
SCENE = load_scene("desktop_cell")
NO_LOSS = KinectConfig(frame_drop_prob=0.0, finger_dropout_prob=0.0)
FINGER = np.array([j in FINGER_JOINTS for j in JOINTS])
BASE = simulate_worker(TASK, TASK.plans[0], SCENE, SUBJECTS[0], 0)  # 120 Hz


def _synthetic(rate_hz: float, xyz: np.ndarray, joints: tuple[str, ...] = JOINTS, step: Any = None) -> WorkerTrial:
    """A trial with a given skeleton path ``xyz`` (n, joints, 3) sampled at ``rate_hz``; labels from ``step``."""
    n = xyz.shape[0]
    step = np.zeros(n, dtype=np.int64) if step is None else np.asarray(step, dtype=np.int64)
    names = np.array([f"a{s}" for s in step])
    return dataclasses.replace(
        BASE,
        rate_hz=rate_hz,
        t=np.arange(n) / rate_hz,
        joints=joints,
        xyz=xyz,
        step=step,
        action=names,
        motion=names,
        object=names,
        waiting=step % 2 == 1,
        object_positions={"box": xyz[:, 0, :].copy()},
    )


def _still(seconds: float, rate_hz: float = 30.0) -> WorkerTrial:
    """A person who does not move (every joint at the origin): what the sensor reports is its noise alone."""
    n = int(round(seconds * rate_hz)) + 1
    return _synthetic(rate_hz, np.zeros((n, len(JOINTS), 3)))


# -- capture times, latency, labels, interpolation ------------------------------------------------------------


def test_frame_times_latency_and_labels_of_a_hand_computed_case() -> None:
    # 10 Hz trial over 1 s, the wrist at x = t (m); sensor at 4 Hz with a 0.1 s latency
    t = np.arange(11) / 10.0
    xyz = np.zeros((11, 1, 3))
    xyz[:, 0, 0] = t
    tr = _synthetic(10.0, xyz, ("wrist_right",), step=np.arange(11) // 3)
    cfg = dataclasses.replace(NO_LOSS, rate_hz=4.0, noise_std=0.0, finger_noise_std=0.0, latency_s=0.1)
    s = sense(tr, cfg, 0)
    assert s.t.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert s.arrival_t.tolist() == [0.1, 0.35, 0.6, 0.85, 1.1]
    # linear interpolation of a linear path is the path itself
    np.testing.assert_allclose(s.true_xyz[:, 0, 0], s.t, atol=1e-15)
    assert np.array_equal(s.xyz, s.true_xyz)  # no noise
    # labels: the last sample at or before t_k (samples 0, 2, 5, 7, 10 -> steps 0, 0, 1, 2, 3)
    assert s.step.tolist() == [0, 0, 1, 2, 3]
    assert s.action.tolist() == ["a0", "a0", "a1", "a2", "a3"]
    assert s.waiting.tolist() == [False, False, True, False, True]
    np.testing.assert_allclose(s.object_positions["box"][:, 0], s.t, atol=1e-15)


def test_default_rate_and_latency_on_a_real_trial() -> None:
    sensed = sense(BASE, None, 1)
    cfg = KinectConfig()
    assert sensed.config == cfg and cfg.rate_hz == 30.0 and cfg.latency_s == 0.06
    n = math.floor(BASE.t[-1] * 30 + 1e-9) + 1
    assert len(sensed) == n
    np.testing.assert_array_equal(sensed.t, np.arange(n) / 30.0)
    assert BASE.t[-1] - 1 / 30 < sensed.t[-1] <= BASE.t[-1]
    np.testing.assert_array_equal(sensed.arrival_t, sensed.t + 0.06)
    # 120 Hz trial, 30 Hz sensor: every fourth sample, exactly
    i = np.arange(len(sensed)) * 4
    assert np.array_equal(sensed.true_xyz, BASE.xyz[i])
    assert np.array_equal(sensed.step, BASE.step[i]) and np.array_equal(sensed.motion, BASE.motion[i])
    assert np.array_equal(sensed.object, BASE.object[i]) and np.array_equal(sensed.action, BASE.action[i])
    assert np.array_equal(sensed.waiting, BASE.waiting[i])
    assert all(np.array_equal(sensed.object_positions[k], v[i]) for k, v in BASE.object_positions.items())


def test_interpolates_between_samples_like_numpy() -> None:
    tr = simulate_worker(TASK, TASK.plans[0], SCENE, SUBJECTS[0], 5, rate_hz=100.0)  # 100 Hz: no common grid
    sensed = sense(tr, NO_LOSS, 0)
    j = JOINTS.index("wrist_right")
    for axis in range(3):
        expected = np.interp(sensed.t, tr.t, tr.xyz[:, j, axis])
        np.testing.assert_allclose(sensed.true_xyz[:, j, axis], expected, atol=1e-12)
    k = np.searchsorted(tr.t, sensed.t + 1e-9, side="right") - 1
    assert np.array_equal(sensed.step, tr.step[k])


def test_a_longer_duration_holds_the_last_pose() -> None:
    cfg = dataclasses.replace(NO_LOSS, noise_std=0.0, finger_noise_std=0.0)
    end = float(BASE.t[-1])
    s = sense(BASE, cfg, 0, duration=end + 2.0)
    assert len(s) == math.floor((end + 2.0) * 30 + 1e-9) + 1
    after = s.t > end
    assert after.sum() >= 59
    assert np.array_equal(s.true_xyz[after], np.broadcast_to(BASE.xyz[-1], s.true_xyz[after].shape))
    assert (s.step[after] == BASE.step[-1]).all()


def test_a_fixed_duration_makes_frames_independent_of_the_trials_length() -> None:
    """The module's promise for the online worker: trials that agree up to some time give the same frames."""
    half = len(BASE) // 2
    short = dataclasses.replace(
        BASE,
        t=BASE.t[:half],
        xyz=BASE.xyz[:half],
        step=BASE.step[:half],
        action=BASE.action[:half],
        motion=BASE.motion[:half],
        object=BASE.object[:half],
        waiting=BASE.waiting[:half],
        object_positions={k: v[:half] for k, v in BASE.object_positions.items()},
    )
    duration = float(BASE.t[-1]) + 1.0
    a, b = sense(BASE, None, 7, duration=duration), sense(short, None, 7, duration=duration)
    assert len(a) == len(b)
    same = a.t <= short.t[-1]
    assert same.sum() > 100
    assert np.array_equal(a.xyz[same], b.xyz[same], equal_nan=True)
    assert np.array_equal(a.valid, b.valid) and np.array_equal(a.dropped, b.dropped)  # the draws do not depend on it
    assert not np.array_equal(a.xyz[~same], b.xyz[~same], equal_nan=True)  # after the cut the trials differ


# -- noise ----------------------------------------------------------------------------------------------------


def test_noise_is_zero_mean_gaussian_with_the_configured_std_per_group() -> None:
    cfg = dataclasses.replace(NO_LOSS, noise_std=0.012, finger_noise_std=0.03)
    s = sense(_still(200.0), cfg, 2)  # 6001 frames
    assert s.valid.all()
    err = s.xyz - s.true_xyz
    body, finger = err[:, ~FINGER].ravel(), err[:, FINGER].ravel()
    # std within ~4 standard errors (se of a sample std ~ std / sqrt(2 n))
    assert np.std(body) == pytest.approx(0.012, rel=4 / math.sqrt(2 * body.size))
    assert np.std(finger) == pytest.approx(0.03, rel=4 / math.sqrt(2 * finger.size))
    assert abs(np.mean(body)) < 4 * 0.012 / math.sqrt(body.size)
    # Gaussian: a Kolmogorov-Smirnov test against N(0, std) does not reject
    assert stats.kstest(body / 0.012, "norm").pvalue > 1e-3
    assert stats.kstest(finger / 0.03, "norm").pvalue > 1e-3


def test_noise_is_independent_across_axes_joints_and_frames() -> None:
    s = sense(_still(200.0), dataclasses.replace(NO_LOSS, noise_std=0.01), 3)
    e = (s.xyz - s.true_xyz)[:, ~FINGER]  # (n, joints, 3)
    n = e.shape[0]
    bound = 4 / math.sqrt(n)  # |r| of independent samples is about N(0, 1/n)
    assert abs(np.corrcoef(e[:, 0, 0], e[:, 0, 1])[0, 1]) < bound  # x and y of one joint
    assert abs(np.corrcoef(e[:, 0, 0], e[:, 1, 0])[0, 1]) < bound  # two joints
    assert abs(np.corrcoef(e[1:, 0, 0], e[:-1, 0, 0])[0, 1]) < bound  # consecutive frames


def test_a_noiseless_sensor_reports_the_truth() -> None:
    quiet = sense(BASE, dataclasses.replace(NO_LOSS, noise_std=0.0, finger_noise_std=0.0), 2)
    assert np.array_equal(quiet.xyz, quiet.true_xyz)


# -- losses ---------------------------------------------------------------------------------------------------


def test_drop_rates_match_the_configured_probabilities() -> None:
    cfg = KinectConfig(frame_drop_prob=0.2, finger_dropout_prob=0.3, joint_dropout_prob=0.1)
    s = sense(_still(100.0), cfg, 3)
    n = len(s)
    assert s.dropped.mean() == pytest.approx(0.2, abs=4 * math.sqrt(0.2 * 0.8 / n))
    kept = s.valid[~s.dropped]
    m_f, m_o = kept[:, FINGER].size, kept[:, ~FINGER].size
    assert 1 - kept[:, FINGER].mean() == pytest.approx(0.3, abs=4 * math.sqrt(0.3 * 0.7 / m_f))
    assert 1 - kept[:, ~FINGER].mean() == pytest.approx(0.1, abs=4 * math.sqrt(0.1 * 0.9 / m_o))


def test_a_lost_frame_keeps_its_row_with_every_joint_invalid() -> None:
    s = sense(BASE, KinectConfig(frame_drop_prob=0.2, finger_dropout_prob=0.3), 4)
    assert s.dropped.any()
    assert not s.valid[s.dropped].any() and np.isnan(s.xyz[s.dropped]).all()
    assert np.array_equal(np.isnan(s.xyz).any(axis=2), ~s.valid)  # invalid <=> NaN, a whole joint at a time
    assert np.array_equal(np.isnan(s.xyz).all(axis=2), ~s.valid)
    # rows stay aligned with their capture times; the frames iterator skips lost ones unless asked
    frames = list(s.frames())
    assert [f.t for f in frames] == s.t[~s.dropped].tolist()
    assert len(list(s.frames(include_dropped=True))) == len(s)


def test_default_losses_touch_only_fingers_and_whole_frames() -> None:
    s = sense(_still(100.0), None, 5)
    kept = s.valid[~s.dropped]
    assert kept[:, ~FINGER].all()  # joint_dropout_prob = 0: a body joint is lost only with its frame
    assert not kept[:, FINGER].all()
    n = len(s)
    assert s.dropped.mean() == pytest.approx(0.01, abs=4 * math.sqrt(0.01 * 0.99 / n))
    assert 1 - kept[:, FINGER].mean() == pytest.approx(0.05, abs=4 * math.sqrt(0.05 * 0.95 / kept[:, FINGER].size))


def test_pose_frame_is_stamped_with_the_capture_time_and_is_a_copy() -> None:
    s = sense(BASE, None, 6)
    k = int(np.flatnonzero(~s.dropped)[3])
    f = s.pose_frame(k)
    assert isinstance(f, PoseFrame) and f.t == s.t[k] != s.arrival_t[k]
    assert f.joints == s.joints and np.array_equal(f.valid, s.valid[k])
    assert np.array_equal(f.xyz, s.xyz[k], equal_nan=True)
    f.xyz[0] = 99.0
    assert s.xyz[k, 0, 0] != 99.0


# -- determinism ----------------------------------------------------------------------------------------------


def test_same_seed_same_frames_bit_for_bit() -> None:
    a = sense(BASE, None, 9)
    b = sense(BASE, None, np.random.default_rng(9))
    c = sense(BASE, None, 10)
    assert a.xyz.tobytes() == b.xyz.tobytes()
    assert np.array_equal(a.valid, b.valid) and np.array_equal(a.dropped, b.dropped)
    assert not np.array_equal(a.xyz, c.xyz, equal_nan=True)


def test_the_draws_happen_in_a_fixed_order_whatever_the_configuration() -> None:
    """Changing a noise level scales the same draws; changing a loss probability leaves the noise draws alone."""
    tr = _still(20.0)
    lo = sense(tr, dataclasses.replace(NO_LOSS, noise_std=0.01, finger_noise_std=0.02), 11)
    hi = sense(tr, dataclasses.replace(NO_LOSS, noise_std=0.03, finger_noise_std=0.06), 11)
    np.testing.assert_allclose(hi.xyz, 3 * lo.xyz, rtol=1e-12, atol=0)
    lossy = sense(tr, dataclasses.replace(NO_LOSS, noise_std=0.01, finger_noise_std=0.02, frame_drop_prob=0.3), 11)
    assert lossy.dropped.any()
    ok = lossy.valid
    assert np.array_equal(lossy.xyz[ok], lo.xyz[ok])


# -- configuration and input checks ---------------------------------------------------------------------------


def test_config_takes_ints_and_stores_floats() -> None:
    cfg = KinectConfig(rate_hz=15, latency_s=0)
    assert cfg.rate_hz == 15.0 and isinstance(cfg.rate_hz, float) and isinstance(cfg.latency_s, float)
    assert len(sense(_still(1.0), cfg, 0)) == 16


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rate_hz": 0.0},
        {"noise_std": -0.01},
        {"latency_s": float("inf")},
        {"frame_drop_prob": 1.0},
        {"finger_dropout_prob": -0.1},
        {"joint_dropout_prob": True},
        {"noise_std": "0.01"},
        {"finger_joints": "thumb_right"},
    ],
)
def test_kinect_config_validation(kwargs: dict[str, Any]) -> None:
    with pytest.raises(ConfigError, match=f"KinectConfig.{next(iter(kwargs))} must be"):
        KinectConfig(**kwargs)


def test_sense_rejects_bad_input() -> None:
    with pytest.raises(ConfigError, match="config must be a KinectConfig"):
        sense(BASE, {"rate_hz": 30.0}, 0)  # type: ignore[arg-type]
    empty = _synthetic(30.0, np.zeros((0, len(JOINTS), 3)))
    with pytest.raises(ConfigError, match="no samples"):
        sense(empty, None, 0)
    for bad in (-1.0, math.nan, math.inf):
        with pytest.raises(ConfigError, match="duration must be a finite time >= 0 s"):
            sense(BASE, None, 0, duration=bad)

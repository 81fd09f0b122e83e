"""Perception: motion features, the stream cleaner's policy for bad frames, recording files, the card-task data."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from workmate.errors import ConfigError, WorkmateError
from workmate.perception import (
    ARM_JOINTS,
    CARD_TASK_RATE_HZ,
    FINGER_JOINTS,
    FULL_FEATURES,
    WRIST_FEATURES,
    CardClip,
    DataNotFoundError,
    FeatureExtractor,
    FeatureSpec,
    FrameError,
    GapPolicy,
    PoseFrame,
    Recording,
    StreamCleaner,
    extract_features,
    feature_spec,
    find_card_task_data,
    interpolate_gaps,
    load_card_task,
    load_recording,
    save_recording,
)
from workmate.perception.files import MAX_COORDINATE_M, LoadRepairs, read_npz
from workmate.task import load_task

ARM = ARM_JOINTS  # shoulder, elbow, wrist, hand (right)
CARD_ACTIONS = (
    "take_card take_red_sharpie draw_lines take_baymax take_scissors cut_out_baymax take_glue_stick "
    "put_glue_on_baymax stick_baymax_on_card take_black_sharpie write_words bring_item_back"
).split()


def frame(t: float, positions: dict[str, Sequence[float] | None]) -> PoseFrame:
    return PoseFrame.from_dict(t, positions)


def arm_frame(t: float, offset: float = 0.0, missing: Sequence[str] = ()) -> PoseFrame:
    """The four arm joints at fixed places shifted by ``offset`` (m) along x; ``missing`` joints unseen."""
    base = {j: (0.1 * i + offset, 0.3, 1.0) for i, j in enumerate(ARM)}
    return frame(t, {j: (None if j in missing else p) for j, p in base.items()})


# ---------------------------------------------------------------------------------------------------- features


def test_feature_spec_dims_and_names() -> None:
    assert FULL_FEATURES.position_joints == ("wrist_right",)
    assert FULL_FEATURES.velocity_joints == FINGER_JOINTS
    assert FULL_FEATURES.dim == 9
    assert FULL_FEATURES.names[:4] == ("wrist_right.x", "wrist_right.y", "wrist_right.z", "hand_tip_right.vx")
    assert FULL_FEATURES.names[-1] == "thumb_right.vz"
    assert WRIST_FEATURES.dim == len(WRIST_FEATURES.names) == 6
    assert WRIST_FEATURES.names[3:] == ("wrist_right.vx", "wrist_right.vy", "wrist_right.vz")
    assert feature_spec("full") is FULL_FEATURES and feature_spec("wrist") is WRIST_FEATURES
    assert FeatureSpec(["a"], []).position_joints == ("a",)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("pos", "vel", "words"),
    [
        ((), (), "at least one"),
        (("wrist_right", "wrist_right"), (), "duplicate"),
        (("wrist_right",), ("thumb_right", "thumb_right"), "duplicate"),
        ("wrist_right", (), "tuple of non-empty joint names"),
        (("",), (), "non-empty"),
    ],
)
def test_feature_spec_rejects_bad_config(pos: Any, vel: Any, words: str) -> None:
    with pytest.raises(ConfigError, match=words):
        FeatureSpec(pos, vel)


def test_feature_spec_lookup_names_the_choices() -> None:
    with pytest.raises(ConfigError, match=r"'fingers'.*full, wrist"):
        feature_spec("fingers")


def _analytic(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth hand path: position (m), velocity (m/s), and a bound on the acceleration's magnitude per axis."""
    p = np.array([0.3 * math.sin(2.0 * t), 0.2 * math.cos(3.0 * t), 0.9 + 0.1 * t * t])
    v = np.array([0.6 * math.cos(2.0 * t), -0.6 * math.sin(3.0 * t), 0.2 * t])
    a_max = np.array([1.2, 1.8, 0.2])
    return p, v, a_max


def test_velocities_match_the_analytic_derivative() -> None:
    """Backward difference over irregular timestamps: error <= |p''|max * dt / 2 per axis."""
    rng = np.random.default_rng(0)
    ts = np.cumsum(rng.uniform(0.005, 0.02, 200))
    ex = FeatureExtractor(FULL_FEATURES)
    prev_t = None
    for t in ts:
        p, v, a_max = _analytic(t)
        x = ex.step(frame(t, {"wrist_right": p, "hand_tip_right": p, "thumb_right": 2 * p}))
        np.testing.assert_allclose(x[:3], p)
        if prev_t is None:
            np.testing.assert_array_equal(x[3:], 0.0)  # first frame: velocities 0
        else:
            dt = t - prev_t
            assert np.all(np.abs(x[3:6] - v) <= a_max * dt / 2 + 1e-12)
            assert np.all(np.abs(x[6:9] - 2 * v) <= 2 * a_max * dt / 2 + 1e-12)
        prev_t = t
    assert ex.ready


def test_missing_joint_holds_and_comes_back_with_the_average_velocity() -> None:
    ex = FeatureExtractor(WRIST_FEATURES)
    x0 = ex.step(frame(0.0, {"wrist_right": (0.0, 0.0, 1.0)}))
    x1 = ex.step(frame(0.1, {"wrist_right": (0.1, 0.0, 1.0)}))
    np.testing.assert_allclose(x0, [0, 0, 1, 0, 0, 0])
    np.testing.assert_allclose(x1, [0.1, 0, 1, 1.0, 0, 0])
    held = ex.step(frame(0.2, {"wrist_right": None}))
    np.testing.assert_allclose(held, [0.1, 0, 1, 0, 0, 0])  # held position, velocity 0
    back = ex.step(frame(0.4, {"wrist_right": (0.4, 0.0, 1.0)}))
    # (0.4 - 0.1) m over the 0.3 s since the joint was last seen
    np.testing.assert_allclose(back, [0.4, 0, 1, 1.0, 0, 0])


def test_not_ready_until_every_joint_is_seen() -> None:
    ex = FeatureExtractor(FULL_FEATURES)
    x = ex.step(frame(0.0, {"wrist_right": (1.0, 2.0, 3.0), "hand_tip_right": None}))
    assert not ex.ready
    np.testing.assert_allclose(x, [1, 2, 3, 0, 0, 0, 0, 0, 0])  # unseen joints contribute 0
    ex.step(frame(0.1, {"wrist_right": (1.0, 2.0, 3.0), "hand_tip_right": (0, 0, 0), "thumb_right": (0, 0, 0)}))
    assert ex.ready
    ex.reset()
    assert not ex.ready
    np.testing.assert_array_equal(ex.step(frame(0.0, {"thumb_right": (5, 5, 5)})), np.zeros(9))


@pytest.mark.parametrize("bad", [None, "frame", 3.0])
def test_extractor_ignores_non_frames(bad: Any) -> None:
    ex = FeatureExtractor(WRIST_FEATURES)
    x = ex.step(frame(0.0, {"wrist_right": (1.0, 0.0, 0.0)}))
    np.testing.assert_array_equal(ex.step(bad), x)


@pytest.mark.parametrize("t_bad", [math.nan, math.inf, 0.1, 0.05])
def test_extractor_ignores_bad_or_repeated_timestamps(t_bad: float) -> None:
    ex = FeatureExtractor(WRIST_FEATURES)
    ex.step(frame(0.0, {"wrist_right": (0.0, 0.0, 0.0)}))
    x = ex.step(frame(0.1, {"wrist_right": (0.1, 0.0, 0.0)}))
    np.testing.assert_array_equal(ex.step(frame(t_bad, {"wrist_right": (9.0, 9.0, 9.0)})), x)
    # and the state did not move: the next good frame differences against t = 0.1
    np.testing.assert_allclose(ex.step(frame(0.2, {"wrist_right": (0.2, 0.0, 0.0)})), [0.2, 0, 0, 1.0, 0, 0])


def test_extract_features_is_the_step_loop() -> None:
    rng = np.random.default_rng(1)
    frames = [
        frame(0.03 * k, {"wrist_right": rng.normal(size=3), "hand_tip_right": None if k % 3 else rng.normal(size=3)})
        for k in range(20)
    ]
    ex = FeatureExtractor(FULL_FEATURES)
    expected = np.stack([ex.step(f) for f in frames])
    np.testing.assert_array_equal(extract_features(frames, FULL_FEATURES), expected)
    assert extract_features([], WRIST_FEATURES).shape == (0, 6)


# ------------------------------------------------------------------------------------------ stream: the policy


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"hold_s": -0.1}, "hold_s"),
        ({"hold_s": math.nan}, "hold_s"),
        ({"hold_s": math.inf}, "hold_s"),
        ({"max_joint_speed": 0.0}, "max_joint_speed"),
        ({"max_joint_speed": math.nan}, "max_joint_speed"),
        ({"stale_after_s": 0.0}, "stale_after_s"),
        ({"stale_after_s": math.inf}, "stale_after_s"),
        ({"min_dt": 0.0}, "min_dt"),
        ({"min_dt": True}, "min_dt"),
        ({"min_dt": "0.1"}, "min_dt"),
        ({"required_joints": "wrist_right"}, "required_joints"),
        ({"required_joints": ("wrist_right", "wrist_right")}, "required_joints"),
    ],
)
def test_gap_policy_rejects_bad_values(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError, match=f"GapPolicy.{field}"):
        GapPolicy(**kwargs)


def test_gap_policy_defaults_and_allowed_values() -> None:
    p = GapPolicy()
    assert (p.hold_s, p.max_joint_speed, p.stale_after_s, p.required_joints, p.min_dt) == (0.2, 4.0, 0.2, ARM, 1e-4)
    assert GapPolicy(max_joint_speed=math.inf, hold_s=0.0, required_joints=[]).required_joints == ()  # type: ignore[arg-type]


def test_clean_stream_passes_through() -> None:
    c = StreamCleaner()
    for k in range(10):
        f = arm_frame(k / 30, offset=0.01 * k)
        out = c.step(f)
        assert out is not None and not out.stale and not out.held.any()
        np.testing.assert_array_equal(out.frame.xyz, f.xyz)
        assert out.frame.t == f.t and out.frame.joints == f.joints
        assert out.gap_s == pytest.approx(0.0 if k == 0 else 1 / 30)
    s = c.stats
    assert (s.received, s.accepted, s.dropped, s.joints_held, s.stale_frames) == (10, 10, 0, 0, 0)
    assert not c.is_stale(10 / 30)


@pytest.mark.parametrize(
    ("bad", "counter"),
    [
        ("not a frame", "dropped_malformed"),
        (None, "dropped_malformed"),
        (arm_frame(math.nan), "dropped_bad_time"),
        (arm_frame(math.inf), "dropped_bad_time"),
        (arm_frame(0.1), "dropped_duplicate"),
        (arm_frame(0.1 + 5e-5), "dropped_duplicate"),
        (arm_frame(0.05), "dropped_out_of_order"),
        (arm_frame(0.2, missing=ARM), "dropped_empty"),
    ],
)
def test_bad_frames_are_dropped_and_counted(bad: Any, counter: str) -> None:
    c = StreamCleaner()
    assert c.step(arm_frame(0.0)) is not None
    assert c.step(arm_frame(0.1)) is not None
    assert c.step(bad) is None
    stats = c.stats.to_dict()
    assert stats[counter] == 1
    assert sum(v for k, v in stats.items() if k.startswith("dropped_")) == 1
    assert (stats["received"], stats["accepted"]) == (3, 2)
    # the dropped frame changed nothing: the next frame's gap is measured from t = 0.1
    out = c.step(arm_frame(0.1 + 1 / 30))
    assert out is not None and out.gap_s == pytest.approx(1 / 30)


def test_missing_joint_is_held_then_expires() -> None:
    c = StreamCleaner()
    c.step(arm_frame(0.0))
    wrist = ARM.index("wrist_right")
    seen = arm_frame(0.0).xyz[wrist]
    held_frames = []
    for k in range(1, 10):  # wrist lost from t = 1/30 on
        out = c.step(arm_frame(k / 30, missing=("wrist_right",)))
        assert out is not None
        held_frames.append(bool(out.held[wrist]))
        if k / 30 <= 0.2:
            assert out.held[wrist] and not out.stale
            np.testing.assert_array_equal(out.frame.position("wrist_right"), seen)
        else:
            assert not out.held[wrist] and out.stale  # required joint gone beyond the hold
            assert out.frame.position("wrist_right") is None
    s = c.stats
    assert s.joints_held == sum(held_frames) == 6
    assert s.joints_expired == 1  # once per gap, not once per frame
    assert s.stale_frames == 3
    back = c.step(arm_frame(0.4))
    assert back is not None and not back.stale and back.frame.valid.all()


def test_tracking_jump_is_rejected_held_and_recovers() -> None:
    c = StreamCleaner()
    c.step(arm_frame(0.0))
    wrist = ARM.index("wrist_right")
    p0 = arm_frame(0.0).xyz[wrist]
    jumped = arm_frame(0.0).xyz.copy()
    jumped[wrist, 0] += 0.5  # 0.5 m in 1/30 s = 15 m/s
    out = c.step(PoseFrame(1 / 30, ARM, jumped, np.ones(4, bool)))
    assert out is not None and out.held[wrist]
    np.testing.assert_array_equal(out.frame.position("wrist_right"), p0)
    assert c.stats.jumps_rejected == 1
    # the same position 0.15 s after the last accepted one: 0.5 / 0.15 = 3.3 m/s, plausible again
    out = c.step(PoseFrame(0.15, ARM, jumped, np.ones(4, bool)))
    assert out is not None and not out.held[wrist]
    np.testing.assert_array_equal(out.frame.position("wrist_right"), jumped[wrist])
    assert c.stats.jumps_rejected == 1


def test_long_gap_flags_stale_and_is_stale_follows_time() -> None:
    c = StreamCleaner()
    assert c.is_stale(0.0)  # nothing accepted yet
    c.step(arm_frame(0.0))
    assert not c.is_stale(0.1) and not c.is_stale(0.2)
    assert c.is_stale(0.25) and c.is_stale(math.nan)
    out = c.step(arm_frame(0.5))
    assert out is not None and out.stale and out.gap_s == pytest.approx(0.5)
    assert c.stats.stale_frames == 1
    c.step(arm_frame(0.5 + 1 / 30, missing=("elbow_right",)))
    assert not c.is_stale(0.6)  # elbow held
    assert c.is_stale(0.75)  # 0.25 s since the elbow was last seen, beyond the hold


def test_required_joint_absent_from_the_frame_is_stale() -> None:
    c = StreamCleaner(GapPolicy(required_joints=("wrist_right",)))
    out = c.step(frame(0.0, {"head": (0, 0, 1.7)}))
    assert out is not None and out.stale
    out = c.step(frame(0.1, {"head": (0, 0, 1.7), "wrist_right": (0.3, 0.3, 1.0)}))
    assert out is not None and not out.stale


def test_stats_are_a_copy_summary_and_reset() -> None:
    c = StreamCleaner()
    c.step(arm_frame(0.0))
    c.step(arm_frame(0.0))
    s = c.stats
    s.accepted = 99
    assert c.stats.accepted == 1
    text = c.stats.summary()
    assert "received 2, accepted 1, dropped 1 (duplicate 1)" in text and "stale frames 0" in text
    assert set(c.stats.to_dict()) >= {"received", "accepted", "jumps_rejected", "stale_frames"}
    c.reset()
    assert c.stats.received == 0
    out = c.step(arm_frame(0.0))  # t = 0 again is fine after a reset
    assert out is not None and out.gap_s == 0.0


# Mostly a plausible 30 Hz stream with small moves, salted with every kind of trouble: gaps, repeated, early and
# non-finite timestamps, joints lost or NaN, big jumps, things that are not frames. Each item carries a die roll
# (0..9) that picks how it goes wrong, so the trouble stays a minority.
times = st.tuples(st.floats(0.01, 0.05), st.floats(-0.05, 0.4), st.sampled_from([0.0, 1e-5, math.nan, math.inf]))
small = arrays(np.float64, (4, 3), elements=st.floats(-0.1, 0.1))
large = arrays(np.float64, (4, 3), elements=st.floats(-2, 2) | st.just(math.nan))
seen = arrays(np.bool_, (4,), elements=st.sampled_from([True, True, True, True, False]))
items = st.tuples(st.integers(0, 9), st.integers(0, 9), times, small, large, seen)
JUNK: list[Any] = ["junk", None, 1.0]


def _build(seq: list[Any]) -> list[Any]:
    """Frames from the items: timestamps and positions accumulate (a NaN move does not stick)."""
    out, base, pos = [], 0.0, np.zeros((4, 3))
    for roll_t, roll_p, (dt_ok, dt_odd, dt_bad), small_move, large_move, valid in seq:
        if roll_t == 0:
            out.append(JUNK[roll_p % 3])
            continue
        t = base + (dt_ok if roll_t > 3 else dt_odd if roll_t > 1 else dt_bad)
        if math.isfinite(t):
            base = max(base, t)
        xyz = pos + (small_move if roll_p > 1 else large_move)
        pos = np.where(np.isfinite(xyz), xyz, pos)
        out.append(PoseFrame(t, ARM, xyz, valid))
    return out


@settings(max_examples=150, deadline=None)
@given(st.lists(items, max_size=40))
def test_cleaner_never_raises_and_counters_add_up(seq: list[Any]) -> None:
    # the rules before re-anchoring (never re-anchoring within 40 frames); tests/test_stream.py fuzzes the defaults
    policy = GapPolicy(reanchor_frames=1000, time_jump_frames=math.inf)
    c = StreamCleaner(policy)
    observed: dict[str, tuple[np.ndarray, float]] = {}  # last accepted (not held) position and time per joint
    outs = [c.step(f) for f in _build(seq)]
    accepted = [o for o in outs if o is not None]
    s = c.stats
    assert s.received == len(seq)
    assert s.received == s.accepted + s.dropped
    assert s.accepted == len(accepted)
    assert s.dropped == (
        s.dropped_bad_time + s.dropped_duplicate + s.dropped_out_of_order + s.dropped_malformed + s.dropped_empty
    )
    assert s.dropped_time_jump == s.time_re_anchors == s.position_re_anchors == 0
    assert s.joints_held == sum(int(o.held.sum()) for o in accepted)
    assert s.stale_frames == sum(o.stale for o in accepted)
    ts = [o.frame.t for o in accepted]
    assert all(math.isfinite(t) for t in ts)
    assert all(b - a >= policy.min_dt for a, b in zip(ts, ts[1:], strict=False))
    for o in accepted:
        f, t = o.frame, o.frame.t
        assert not (o.held & ~f.valid).any()
        for i, j in enumerate(f.joints):
            if o.held[i]:
                p, t_obs = observed[j]
                assert t - t_obs <= policy.hold_s
                np.testing.assert_array_equal(f.xyz[i], p)
            elif f.valid[i]:
                if j in observed:
                    p, t_obs = observed[j]
                    assert np.linalg.norm(f.xyz[i] - p) <= policy.max_joint_speed * (t - t_obs) + 1e-9
                observed[j] = (f.xyz[i], t)
        missing_required = any(f.position(j) is None for j in policy.required_joints)
        assert o.stale == (o.gap_s > policy.stale_after_s or missing_required)


@settings(max_examples=100, deadline=None)
@given(st.lists(items, max_size=30))
def test_extractor_never_raises_and_holds_the_last_wrist(seq: list[Any]) -> None:
    ex = FeatureExtractor(WRIST_FEATURES)
    last_t, last_p = -math.inf, np.zeros(3)
    for f in _build(seq):
        x = ex.step(f)
        assert x.shape == (6,)
        if isinstance(f, PoseFrame) and math.isfinite(f.t) and f.t > last_t:
            last_t = f.t
            p = f.position("wrist_right")
            last_p = p if p is not None else last_p
        np.testing.assert_array_equal(x[:3], last_p)


# -------------------------------------------------------------------------------------- stream: offline fill


def _line(t: float, visible: bool = True) -> PoseFrame:
    """Wrist moving at 1 m/s along x; the elbow fixed."""
    return frame(t, {"wrist_right": (t, 0.0, 1.0), "elbow_right": (0.0, 0.0, 1.0) if visible else None})


def test_interpolate_gaps_fills_short_gaps_linearly() -> None:
    ts = [k / 30 for k in range(10) if k not in (3, 4, 8)]  # a 2-frame gap and a 1-frame gap
    frames = [_line(t, visible=t != 5 / 30) for t in ts]
    out, n = interpolate_gaps(frames, max_gap_s=0.1, rate_hz=30.0)
    assert n == 3 and len(out) == 10
    np.testing.assert_allclose([f.t for f in out], np.arange(10) / 30)
    for f in out:
        np.testing.assert_allclose(f.position("wrist_right"), (f.t, 0.0, 1.0))
    # elbow: invalid at the far end of the first gap, so not interpolated inside it
    assert out[3].position("elbow_right") is None and out[4].position("elbow_right") is None
    np.testing.assert_allclose(out[8].position("elbow_right"), (0.0, 0.0, 1.0))
    assert out[0] is frames[0]  # original frames are passed through


def test_interpolate_gaps_leaves_long_gaps_and_bad_times() -> None:
    frames = [_line(0.0), _line(0.3), _line(0.2), _line(0.2), _line(math.nan), _line(0.3)]
    out, n = interpolate_gaps(frames, max_gap_s=0.1)
    assert n == 0 and out == frames
    assert interpolate_gaps([]) == ([], 0)
    with pytest.raises(ConfigError, match="rate_hz"):
        interpolate_gaps(frames, rate_hz=0.0)
    with pytest.raises(ConfigError, match="max_gap_s"):
        interpolate_gaps(frames, max_gap_s=math.nan)


# ---------------------------------------------------------------------------------------------------- files


def _recording(labels: bool = True) -> Recording:
    rng = np.random.default_rng(3)
    t = np.array([0.0, 0.05, 0.1, 0.1, 0.05, 0.2, math.nan, 0.3])  # duplicate, out of order, NaN: kept as is
    xyz = rng.normal(size=(8, 3, 3))
    valid = np.ones((8, 3), dtype=bool)
    valid[2, 1] = False
    valid[5] = False  # a frame with no valid joint survives the file too
    xyz[3, 0] = np.nan
    motion = tuple("taking taking cutting cutting cutting , gluing gluing".split(" ")) if labels else None
    obj = ("card", "card", "", "", "baymax", 'say "hi"', "x", "x") if labels else None
    return Recording(t, ("wrist_right", "elbow_right", "hand_tip_right"), xyz, valid, motion, obj, "test")


def _assert_same(a: Recording, b: Recording) -> None:
    np.testing.assert_array_equal(a.t, b.t)
    assert a.joints == b.joints
    np.testing.assert_array_equal(a.valid, b.valid)
    np.testing.assert_array_equal(a.xyz[a.valid], b.xyz[b.valid])
    assert (a.motion, a.object) == (b.motion, b.object)


@pytest.mark.parametrize("ext", [".npz", ".csv", ".CSV"])
@pytest.mark.parametrize("labels", [True, False])
def test_recording_round_trip(tmp_path: Path, ext: str, labels: bool) -> None:
    rec = _recording(labels)
    path = tmp_path / f"rec{ext}"
    save_recording(rec, path)
    back = load_recording(path)
    _assert_same(rec, back)
    assert back.source == str(path)
    assert not back.valid[5].any() and not back.valid[3, 0] and not back.valid[2, 1]


def test_recording_basics() -> None:
    rec = _recording()
    assert len(rec) == 8
    assert rec.rate_hz == pytest.approx(20.0)  # median positive step 0.05 s
    frames = list(rec.frames())
    assert [f.t for f in frames][:5] == [0.0, 0.05, 0.1, 0.1, 0.05]
    assert frames[2].position("elbow_right") is None
    np.testing.assert_array_equal(frames[0].position("wrist_right"), rec.xyz[0, 0])
    single = Recording(np.zeros(1), ("a",), np.zeros((1, 1, 3)), np.ones((1, 1), bool))
    assert math.isnan(single.rate_hz)


def test_out_of_order_file_is_replayed_through_the_cleaner(tmp_path: Path) -> None:
    path = tmp_path / "rec.npz"
    save_recording(_recording(), path)
    c = StreamCleaner(GapPolicy(required_joints=(), max_joint_speed=math.inf))
    outs = [c.step(f) for f in load_recording(path).frames()]
    s = c.stats
    assert (s.dropped_duplicate, s.dropped_out_of_order, s.dropped_empty, s.dropped_bad_time) == (1, 1, 1, 1)
    assert [o.frame.t for o in outs if o is not None] == [0.0, 0.05, 0.1, 0.3]


def test_csv_docstring_example(tmp_path: Path) -> None:
    path = tmp_path / "example.csv"
    path.write_text(
        "t,joint,x,y,z,motion,object\n"
        "0.0,wrist_right,0.31,0.42,0.95,taking,card\n"
        "0.0,elbow_right,0.25,0.18,1.02,taking,card\n"
        "\n"
        "0.0333,wrist_right,0.32,0.43,0.95,taking,card\n"
        "0.0333,elbow_right,,,,taking,card\n"
        "0.0333,hand_right,nan,0.1,0.1,taking,card\n"
        "0.0333,wrist_right,0.33,0.43,0.95,taking,card\n",  # a joint named twice: a new frame, same t
        encoding="utf-8",
    )
    rec = load_recording(path)
    assert rec.joints == ("wrist_right", "elbow_right", "hand_right")
    np.testing.assert_array_equal(rec.t, [0.0, 0.0333, 0.0333])
    np.testing.assert_array_equal(rec.valid, [[True, True, False], [True, False, False], [True, False, False]])
    np.testing.assert_allclose(rec.xyz[1, 0], (0.32, 0.43, 0.95))
    assert rec.motion == ("taking",) * 3 and rec.object == ("card",) * 3


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("", "empty file"),
        ("t,joint,x,y,z\n", "no data rows"),
        ("t,joint,x,y\n0,a,1,2\n", r"missing column\(s\) \['z'\]"),
        ("t,joint,x,y,z,colour\n0,a,1,2,3,red\n", r"unknown column\(s\) \['colour'\]; allowed: t,joint,x,y,z"),
        ("t,joint,x,y,z,x\n0,a,1,2,3,4\n", "duplicate column"),
        ("t,joint,x,y,z\n0,a,1,2,3\n0.1,a,1,two,3\n", r"line 3: y 'two' is not a number"),
        ("t,joint,x,y,z\nsoon,a,1,2,3\n", r"line 2: t 'soon' is not a number"),
        ("t,joint,x,y,z\n,a,1,2,3\n", r"line 2: t '' is not a number"),
        ("t,joint,x,y,z\n0,,1,2,3\n", r"line 2: joint is empty"),
        ("t,joint,x,y,z\n0,a,1,2,3,4\n", r"line 2: 6 fields, expected 5"),
        ("t,joint,x,y,z,motion\n0,a,1,2,3,taking\n0,b,1,2,3,cutting\n", r"line 3: motion 'cutting' differs"),
    ],
)
def test_csv_errors_name_file_line_and_what_is_allowed(tmp_path: Path, text: str, words: str) -> None:
    path = tmp_path / "bad.csv"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(FrameError, match=words) as info:
        load_recording(path)
    assert str(path) in str(info.value)


def test_csv_not_utf8(tmp_path: Path) -> None:
    path = tmp_path / "latin.csv"
    path.write_bytes("t,joint,x,y,z\n0,épaule,1,2,3\n".encode("latin-1"))
    with pytest.raises(FrameError, match="not UTF-8"):
        load_recording(path)


def _npz(path: Path, **arrays: Any) -> Path:
    with path.open("wb") as f:
        np.savez(f, **arrays)
    return path


GOOD: dict[str, Any] = {"t": np.arange(2.0), "joints": np.array(["a", "b"]), "xyz": np.full((2, 2, 3), 0.5)}


@pytest.mark.parametrize(
    ("change", "words"),
    [
        ({"t": None}, r"missing key\(s\) \['t'\]; required: t, joints, xyz"),
        ({"valdi": np.ones((2, 2), bool)}, r"unknown key\(s\) \['valdi'\]; allowed: t, joints, xyz, valid"),
        ({"xyz": np.zeros((2, 3, 3))}, r"xyz must have shape \(T, J, 3\) = \(2, 2, 3\), got \(2, 3, 3\)"),
        ({"valid": np.ones((2, 3), bool)}, r"valid must have shape"),
        ({"valid": np.ones((2, 2))}, r"'valid': dtype float64 is not allowed; it must be bool"),
        ({"t": np.array(["0", "1"])}, r"'t': dtype <U1 is not allowed; it must be numeric"),
        ({"t": np.zeros((2, 1))}, r"t must have shape \(T,\)"),
        ({"joints": np.array(["a", "a"])}, r"duplicate names \['a'\]"),
        ({"motion": np.array(["taking"])}, r"motion must have one label per frame \(2\), got 1"),
        ({"object": np.array([1, 2])}, r"'object': dtype int64 is not allowed"),
        ({"joints": np.array([["a", "b"]])}, r"'joints' must be one-dimensional"),
    ],
)
def test_npz_errors_name_file_key_and_what_is_allowed(tmp_path: Path, change: dict[str, Any], words: str) -> None:
    arrays = {k: v for k, v in {**GOOD, **change}.items() if v is not None}
    path = _npz(tmp_path / "bad.npz", **arrays)
    with pytest.raises(FrameError, match=words) as info:
        load_recording(path)
    assert str(path) in str(info.value)


def test_npz_never_unpickles(tmp_path: Path) -> None:
    path = tmp_path / "pickled.npz"
    with path.open("wb") as f:
        np.savez(f, **GOOD, motion=np.array([{"evil": 1}, None], dtype=object))
    with pytest.raises(FrameError, match="key 'motion': dtype object .* not readable without pickle"):
        load_recording(path)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"this is not a zip archive")
    with pytest.raises(FrameError, match="not an .npz archive"):
        load_recording(junk)
    single = tmp_path / "single.npz"
    with single.open("wb") as f:
        np.save(f, np.zeros(3))
    with pytest.raises(FrameError, match="a single .npy array"):
        load_recording(single)


def test_npz_valid_defaults_to_finite(tmp_path: Path) -> None:
    xyz = np.full((2, 2, 3), 0.5)
    xyz[1, 0, 2] = np.nan
    rec = load_recording(_npz(tmp_path / "r.npz", **{**GOOD, "xyz": xyz}))
    np.testing.assert_array_equal(rec.valid, [[True, True], [False, True]])
    assert rec.motion is None and rec.object is None


def test_unknown_extension_and_missing_file(tmp_path: Path) -> None:
    with pytest.raises(FrameError, match=r"unknown recording format '\.txt'; allowed: \.npz, \.csv"):
        load_recording(tmp_path / "rec.txt")
    with pytest.raises(FrameError, match="allowed: .npz, .csv"):
        save_recording(_recording(), tmp_path / "rec.json")
    with pytest.raises(DataNotFoundError, match="no such recording file") as info:
        load_recording(tmp_path / "absent.csv")
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, WorkmateError)


@pytest.mark.parametrize(
    ("kwargs", "words"),
    [
        ({"t": np.zeros(0), "xyz": np.zeros((0, 1, 3)), "valid": np.zeros((0, 1), bool)}, "T >= 1"),
        ({"joints": ()}, "non-empty sequence"),
        ({"joints": "a"}, "non-empty sequence"),
        ({"xyz": [["x"]]}, "numeric arrays"),
        ({"motion": "taking"}, "sequence of strings"),
        ({"object": (1,)}, "sequence of strings"),
    ],
)
def test_recording_rejects_bad_fields(kwargs: dict[str, Any], words: str) -> None:
    base: dict[str, Any] = {"t": np.zeros(1), "joints": ("a",), "xyz": np.zeros((1, 1, 3)), "valid": [[True]]}
    with pytest.raises(FrameError, match=words):
        Recording(**{**base, **kwargs, "source": "mine"})


def test_csv_with_a_byte_order_mark_loads_as_without(tmp_path: Path) -> None:
    """Spreadsheet exports start with U+FEFF; it was read as part of the first column ("missing column(s) ['t']")."""
    plain, bom = tmp_path / "plain.csv", tmp_path / "bom.csv"
    save_recording(_recording(), plain)
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    _assert_same(load_recording(plain), load_recording(bom))


@pytest.mark.parametrize("ext", [".npz", ".csv"])
def test_positions_no_tracker_measures_are_invalid_and_counted(tmp_path: Path, ext: str) -> None:
    """(0, 0, 0) (OpenPose's "not seen") and a coordinate beyond MAX_COORDINATE_M become invalid NaN, counted; a
    position with only some coordinates zero, or just inside the bound, is a measurement."""
    xyz = np.full((4, 3, 3), 0.5)
    xyz[0, 0] = 0.0  # not seen
    xyz[1, 1] = (0.0, 0.0, 0.7)  # a real position on two axes of the frame
    xyz[2, 2] = (1e300, 0.5, 0.5)  # a glitch
    xyz[3, 0] = (0.5, -(MAX_COORDINATE_M + 1), 0.5)
    xyz[3, 1] = (MAX_COORDINATE_M, 0.5, 0.5)  # on the bound: kept
    rec = Recording(np.arange(4.0), ("wrist_right", "elbow_right", "hand_tip_right"), xyz, np.ones((4, 3), bool))
    path = tmp_path / f"r{ext}"
    save_recording(rec, path)
    back = load_recording(path)
    bad = np.zeros((4, 3), bool)
    bad[0, 0] = bad[2, 2] = bad[3, 0] = True
    np.testing.assert_array_equal(back.valid, ~bad)
    assert np.isnan(back.xyz[bad]).all() and np.array_equal(back.xyz[~bad], xyz[~bad])
    assert back.repairs == LoadRepairs(zero_joints=1, out_of_range=2)
    assert (
        "(0, 0, 0) made invalid 1" in back.repairs.summary() and f"+-{MAX_COORDINATE_M:g} m 2" in back.repairs.summary()
    )
    assert rec.repairs is None  # built in Python, not loaded


def test_joints_already_invalid_are_not_counted_as_repairs(tmp_path: Path) -> None:
    xyz = np.zeros((2, 1, 3))
    rec = load_recording(_npz(tmp_path / "r.npz", t=np.arange(2.0), joints=np.array(["a"]), xyz=xyz,
                              valid=np.array([[False], [True]])))  # fmt: skip
    assert not rec.valid.any() and rec.repairs == LoadRepairs(zero_joints=1)


@pytest.mark.parametrize("ext", [".npz", ".csv"])
def test_a_recording_mostly_beyond_the_bound_is_refused(tmp_path: Path, ext: str) -> None:
    """Millimetres (or another frame) are not a glitch: most finite positions beyond the bound refuse the file."""
    xyz = np.full((3, 2, 3), 0.5)
    xyz[:2] *= 1000.0  # 4 of 6 positions in mm
    path = tmp_path / f"mm{ext}"
    save_recording(Recording(np.arange(3.0), ("a", "b"), xyz, np.ones((3, 2), bool)), path)
    with pytest.raises(FrameError, match=r"xyz: 4 of the 6 finite joint positions .* beyond \+-100 m .*millimetres"):
        load_recording(path)
    xyz[1] = 0.5  # 2 of 6: glitches
    save_recording(Recording(np.arange(3.0), ("a", "b"), xyz, np.ones((3, 2), bool)), path)
    assert load_recording(path).repairs == LoadRepairs(out_of_range=2)


def test_object_positions_beyond_the_bound_are_not_observed(tmp_path: Path) -> None:
    oxyz = np.array([[[0.1, 0.2, 0.9], [1e9, 0.0, 0.0]], [[0.1, 0.2, 0.9], [0.3, 0.4, 1.0]]])
    path = _npz(tmp_path / "r.npz", **GOOD, object_names=np.array(["fan", "tape"]), object_xyz=oxyz)
    rec = load_recording(path)
    assert rec.objects_at(0) is not None and set(rec.objects_at(0)) == {"fan"}
    assert rec.repairs is not None and rec.repairs.objects_out_of_range == 1


def test_caps_are_checked_and_named(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Each cap (lowered here to keep the files small) refuses the file with its name, before the data is read."""
    import workmate.perception.files as files

    monkeypatch.setattr(files, "MAX_FRAMES", 3)
    monkeypatch.setattr(files, "MAX_JOINTS", 2)
    monkeypatch.setattr(files, "MAX_POSITIONS", 5)
    monkeypatch.setattr(files, "MAX_CSV_BYTES", 400)
    rows = "".join(f"{k},a,1,1,1\n" for k in range(4))
    cases = {
        "t,joint,x,y,z\n" + rows: r"line 5: frame 4; a recording may hold at most 3 frames \(MAX_FRAMES\)",
        "t,joint,x,y,z\n0,a,1,1,1\n0,b,1,1,1\n0,c,1,1,1\n": r"line 4: joint 'c' is joint 3; .* 2 joints \(MAX_JOINTS",
        "t,joint,x,y,z\n0,a,1,1,1\n1,a,1,1,1\n2,b,1,1,1\n": r"3 frames x 2 joints = 6 positions; at most 5 allowed",
        "t,joint,x,y,z\n" + "0,a,1,1,1\n" * 50: r"the file is 514 bytes; a .csv recording may be at most 400 bytes",
    }
    for text, words in cases.items():
        path = tmp_path / "capped.csv"
        path.write_text(text)
        with pytest.raises(FrameError, match=words):
            load_recording(path)
    npz_cases = {
        "frames": ({**GOOD, "t": np.arange(4.0), "xyz": np.ones((4, 2, 3))}, r"1 <= T <= 3 frames \(MAX_FRAMES\)"),
        "joints": ({**GOOD, "joints": np.array(list("abc"))}, r"joints: 3 names given; 1 to 2 allowed \(MAX_JOINTS\)"),
        "positions": ({**GOOD, "t": np.arange(3.0)}, r"3 frames x 2 joints = 6 positions; .*\(MAX_POSITIONS\)"),
    }
    for name, (content, words) in npz_cases.items():
        with pytest.raises(FrameError, match=words):
            load_recording(_npz(tmp_path / f"{name}.npz", **content))


def test_names_are_printable_and_bounded(tmp_path: Path) -> None:
    bad_csv = {
        "t,joint,x,y,z\n0,wrist\x00right,1,1,1\n": r"line 2: joint 'wrist\\x00right' holds a control character",
        "t,joint,x,y,z,object\n0,a,1,1,1,\x1b[2Jcard\n": r"line 2: object '\\x1b\[2Jcard' holds a control character",
        "t,joint,x,y,z\n0,"
        + "j" * 257
        + ",1,1,1\n": r"joint of 257 characters; at most 256 allowed \(MAX_NAME_CHARS\)",
        "t,joint,x,y,z\n0,a," + "1" * 140_000 + ",1,1\n": r"malformed CSV: field larger than field limit",
    }
    for text, words in bad_csv.items():
        path = tmp_path / "names.csv"
        path.write_text(text)
        with pytest.raises(FrameError, match=words):
            load_recording(path)
    with pytest.raises(FrameError, match=r"key 'joints': 'a\\nb' holds a control character"):
        load_recording(_npz(tmp_path / "j.npz", **{**GOOD, "joints": np.array(["a\nb", "c"])}))
    with pytest.raises(FrameError, match=r"key 'motion': dtype <U300 .* at most 256 allowed \(MAX_NAME_CHARS\)"):
        load_recording(_npz(tmp_path / "m.npz", **GOOD, motion=np.array(["x" * 300, "y"])))


def test_npz_archives_are_checked_before_reading(tmp_path: Path) -> None:
    """A forged 10^12-element header, a member the directory says is 3 GB: refused from headers and ZipInfo."""
    import io
    import tracemalloc
    import zipfile

    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False, "shape": (10**12,)})
    forged = tmp_path / "forged.npz"
    with zipfile.ZipFile(forged, "w") as z:
        z.writestr("t.npy", header.getvalue() + bytes(16))
    tracemalloc.start()
    with pytest.raises(FrameError, match=r"key 't': the header declares shape \(1000000000000,\) .* \(7.3 TiB\)"):
        load_recording(forged)
    assert tracemalloc.get_traced_memory()[1] < 5 * 2**20
    tracemalloc.stop()
    bomb = tmp_path / "bomb.npz"
    save_recording(_recording(), bomb)
    data = bytearray(bomb.read_bytes())
    for sig, offset in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):  # the declared size of every member: 3 GB
        i = data.find(sig)
        while i >= 0:
            data[i + offset : i + offset + 4] = (3_000_000_000).to_bytes(4, "little")
            i = data.find(sig, i + 4)
    bomb.write_bytes(bytes(data))
    with pytest.raises(FrameError, match=r"3,000,000,000 bytes \(2.8 GiB\) uncompressed; a recording member may be"):
        load_recording(bomb)


def test_the_card_task_file_goes_through_the_checked_reader(tmp_path: Path) -> None:
    path = _fake_card_file(tmp_path)
    raw = read_npz(path)
    with np.load(path, allow_pickle=False) as z:
        assert raw.keys() == set(z.files) and all(np.array_equal(raw[k], z[k]) for k in z.files)


# ------------------------------------------------------------------------------------------------ card task

CARD_FILE = Path("data") / "card_task" / "human_kinect_traj.npz"


def _fake_card_file(root: Path, lengths: Sequence[int] = (3, 2)) -> Path:
    """A tiny file with the card-task layout under ``root/data/card_task``: every split the same clips."""
    path = root / CARD_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    n = sum(lengths)
    arrays: dict[str, Any] = {}
    for split in ("train", "valid", "test"):
        arrays[f"{split}_traj_concat"] = (np.arange(3 * n, dtype=np.float32).reshape(n, 3) * 10).astype(np.float32)
        arrays[f"{split}_len"] = np.array(lengths)
        arrays[f"{split}_action"] = np.array([5, 11][: len(lengths)])
        arrays[f"{split}_id"] = np.array([f"clip{i}" for i in range(len(lengths))])
    return _npz(path, **arrays)


def test_card_task_action_order_matches_the_task() -> None:
    assert tuple(load_task("card_task").actions) == tuple(CARD_ACTIONS)


def test_load_synthetic_card_file(tmp_path: Path) -> None:
    path = _fake_card_file(tmp_path)
    data = load_card_task(path)
    assert data.path == path and set(data.splits) == {"train", "valid", "test"}
    a, b = data.splits["valid"]
    assert (a.clip_id, a.action_id, a.action, a.motion, a.object) == ("clip0", 5, "cut_out_baymax", "cutting", "baymax")
    assert (b.action, b.motion, b.object, len(b)) == ("bring_item_back", "bringing_back", "held_item", 2)
    np.testing.assert_allclose(a.xyz, np.arange(9).reshape(3, 3) * 10 / 100)  # centimetres to metres
    np.testing.assert_allclose(b.xyz[0], [0.9, 1.0, 1.1])
    rec = b.to_recording()
    assert rec.joints == ("wrist_right",) and rec.xyz.shape == (2, 1, 3)
    np.testing.assert_allclose(rec.t, [0.0, 1 / CARD_TASK_RATE_HZ])
    assert rec.motion == ("bringing_back",) * 2 and rec.object == ("held_item",) * 2
    assert rec.source == "card_task:clip1"
    x = extract_features(rec.frames(), WRIST_FEATURES)
    np.testing.assert_allclose(x[1, 3:], (b.xyz[1] - b.xyz[0]) * CARD_TASK_RATE_HZ)


def test_bad_card_file(tmp_path: Path) -> None:
    path = _fake_card_file(tmp_path)
    z = dict(np.load(path))
    z["test_len"] = np.array([3, 3])  # lengths no longer add up to the trajectory rows
    bad = _npz(tmp_path / "bad.npz", **z)
    with pytest.raises(FrameError, match="test_traj_concat has shape"):
        load_card_task(bad)
    del z["valid_id"]
    with pytest.raises(FrameError, match=r"missing key\(s\) \['valid_id'\]"):
        load_card_task(_npz(tmp_path / "bad2.npz", **z))
    z = dict(np.load(path))
    z["train_action"] = np.array([5, 12])
    with pytest.raises(FrameError, match=r"action ids \(0..11\)"):
        load_card_task(_npz(tmp_path / "bad3.npz", **z))


def test_find_card_task_data_search_order(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    env_root = tmp_path / "env_shared"
    env_file = _fake_card_file(env_root)
    cwd_file = _fake_card_file(tmp_path / "tree" / "shared")
    deep = tmp_path / "tree" / "clone" / "sub"
    deep.mkdir(parents=True)
    monkeypatch.chdir(deep)
    monkeypatch.setenv("WORKMATE_SHARED", str(env_root))
    assert find_card_task_data(cwd_file) == cwd_file  # explicit first
    assert find_card_task_data(tmp_path / "nowhere.npz") is None  # explicit: nowhere else is looked at
    assert find_card_task_data() == env_file  # then the environment variable
    monkeypatch.setenv("WORKMATE_SHARED", str(tmp_path / "empty"))
    assert find_card_task_data() == cwd_file  # then shared/ in the parents of the current directory
    monkeypatch.delenv("WORKMATE_SHARED")
    assert find_card_task_data() == cwd_file


def test_card_task_data_not_found(tmp_path: Path) -> None:
    absent = tmp_path / "absent.npz"
    with pytest.raises(DataNotFoundError, match="not found; looked at .*absent.npz") as info:
        load_card_task(absent)
    assert isinstance(info.value, FileNotFoundError) and isinstance(info.value, WorkmateError)


REAL = find_card_task_data()
needs_real = pytest.mark.skipif(
    REAL is None,
    reason="card-task data absent: set WORKMATE_SHARED to the folder holding data/card_task/human_kinect_traj.npz",
)


@needs_real
def test_real_card_task_data() -> None:
    data = load_card_task()
    sizes = {k: len(v) for k, v in data.splits.items()}
    assert sizes == {"train": 544, "valid": 60, "test": 121}  # shared/data/card_task/README.md
    clips: list[CardClip] = [c for v in data.splits.values() for c in v]
    assert {c.action for c in clips} == set(CARD_ACTIONS)
    assert all(c.action == CARD_ACTIONS[c.action_id] and c.rate_hz == 20.0 for c in clips)
    # the clip name starts with its upstream action id
    assert all(c.clip_id.split("_")[0] == str(c.action_id) for c in clips)
    xyz = np.concatenate([c.xyz for c in clips])
    assert xyz.shape[1] == 3 and np.isfinite(xyz).all()
    # README: x -31..30, y -9..9, z 45..96 cm, so metres after conversion
    assert -0.35 < xyz[:, 0].min() and xyz[:, 0].max() < 0.35 and 0.4 < xyz[:, 2].min() and xyz[:, 2].max() < 1.0
    rec = data.splits["test"][0].to_recording()
    assert rec.rate_hz == pytest.approx(20.0) and len(rec) == len(data.splits["test"][0])

"""The frame policy that recovers (workmate.perception.stream): outliers in time and space cost a frame or two, a
clock that jumps or resets and a joint that re-identifies re-anchor the stream, every case is counted.

The older rules (holds, jumps, gaps, drops) are tested in tests/test_perception.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import fields
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from workmate.errors import ConfigError
from workmate.perception import ARM_JOINTS, GapPolicy, PoseFrame, StreamCleaner, StreamStats
from workmate.perception.stream import MAX_ABS_TIME_S, CleanedFrame

ARM = ARM_JOINTS  # shoulder, elbow, wrist, hand (right)
WRIST = ARM.index("wrist_right")
K = GapPolicy().reanchor_frames
#: Re-anchoring switched off (within the short streams here): the policy as it was before.
OLD_RULES = GapPolicy(reanchor_frames=1000, time_jump_frames=math.inf)


def arm(t: float, k: int = 0, shift: Sequence[float] | None = None) -> PoseFrame:
    """The four arm joints, the whole arm moving 1 cm per frame along x (0.3 m/s at 30 Hz) at frame ``k``;
    ``shift`` (m, one row per joint, NaN: joint not seen) is added."""
    xyz = np.array([(0.1 * i + 0.01 * k, 0.3, 1.0) for i in range(len(ARM))])
    if shift is not None:
        xyz = xyz + np.asarray(shift, dtype=float)
    return PoseFrame(t, ARM, xyz, np.isfinite(xyz).all(axis=1))


def stream(n: int, rate: float = 30.0) -> list[PoseFrame]:
    return [arm(k / rate, k) for k in range(n)]


def restamp(frames: list[PoseFrame], k: int, t: float) -> None:
    f = frames[k]
    frames[k] = PoseFrame(t, f.joints, f.xyz, f.valid)


def move(frames: list[PoseFrame], k: int, joints: Sequence[int], by: float) -> None:
    f = frames[k]
    xyz = f.xyz.copy()
    xyz[list(joints)] += by
    frames[k] = PoseFrame(f.t, f.joints, xyz, f.valid)


def run(frames: Sequence[Any], policy: GapPolicy | None = None) -> tuple[list[CleanedFrame | None], StreamStats]:
    c = StreamCleaner(policy)
    outs = [c.step(f) for f in frames]
    return outs, c.stats


def counts(s: StreamStats) -> dict[str, int]:
    """The counters that are not zero."""
    return {k: v for k, v in s.to_dict().items() if v}


def accepted_times(outs: list[CleanedFrame | None]) -> list[float]:
    return [o.frame.t for o in outs if o is not None]


# ------------------------------------------------------------------------------------------------ the policy


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"reanchor_frames": 1}, "reanchor_frames"),
        ({"reanchor_frames": 0}, "reanchor_frames"),
        ({"reanchor_frames": 2.5}, "reanchor_frames"),
        ({"reanchor_frames": True}, "reanchor_frames"),
        ({"reanchor_frames": 1001}, "reanchor_frames"),
        ({"time_jump_frames": 0.0}, "time_jump_frames"),
        ({"time_jump_frames": -1.0}, "time_jump_frames"),
        ({"time_jump_frames": math.nan}, "time_jump_frames"),
        ({"time_jump_min_s": 0.0}, "time_jump_min_s"),
        ({"time_jump_min_s": math.inf}, "time_jump_min_s"),
        ({"time_jump_min_s": "1"}, "time_jump_min_s"),
    ],
)
def test_gap_policy_rejects_bad_re_anchoring_values(kwargs: dict[str, Any], field: str) -> None:
    with pytest.raises(ConfigError, match=f"GapPolicy.{field}"):
        GapPolicy(**kwargs)


def test_re_anchoring_defaults() -> None:
    p = GapPolicy()
    assert (p.reanchor_frames, p.time_jump_frames, p.time_jump_min_s) == (3, 10.0, 1.0)
    assert GapPolicy(time_jump_frames=math.inf, reanchor_frames=2).reanchor_frames == 2


def test_time_jump_limit_follows_the_streams_rate() -> None:
    c = StreamCleaner()
    assert c.time_jump_limit() == 1.0  # no rate yet: the floor
    for f in stream(12, rate=30.0):
        c.step(f)
    assert c.time_jump_limit() == 1.0  # 10 frame intervals = 0.33 s, below the floor
    c.reset()
    for f in stream(12, rate=5.0):
        c.step(f)
    assert c.time_jump_limit() == pytest.approx(2.0)  # 10 frame intervals at 5 Hz
    assert StreamCleaner(GapPolicy(time_jump_frames=math.inf)).time_jump_limit() == math.inf


def test_stats_report_the_new_counters() -> None:
    names = {f.name for f in fields(StreamStats)}
    new = {"dropped_time_jump", "time_outliers", "time_re_anchors", "position_outliers", "position_re_anchors"}
    assert new <= names
    s = StreamStats(received=5, accepted=4, dropped_time_jump=1, time_outliers=1, position_re_anchors=2)
    assert s.dropped == 1 and s.to_dict()["time_outliers"] == 1
    text = s.summary()
    assert "dropped 1 (time jump 1)" in text
    assert "time outliers 1, re-anchors 0" in text and "position outliers 0, re-anchors 2" in text


# ------------------------------------------------------------------------------------------------ time


@pytest.mark.parametrize("jump", [1e6, 1e3, 10.0, 1.5, -1.5, -10.0, -1e6, -1e9])
def test_one_far_stamp_costs_that_frame_only(jump: float) -> None:
    frames = stream(20)
    restamp(frames, 10, frames[10].t + jump)
    outs, s = run(frames)
    assert outs[10] is None and all(o is not None for k, o in enumerate(outs) if k != 10)
    assert counts(s) == {"received": 20, "accepted": 19, "dropped_time_jump": 1, "time_outliers": 1}
    assert accepted_times(outs) == [f.t for k, f in enumerate(frames) if k != 10]  # stamps untouched
    assert outs[11] is not None and outs[11].gap_s == pytest.approx(2 / 30) and not outs[11].stale


def test_one_late_stamp_within_the_limit_is_out_of_order() -> None:
    frames = stream(20)
    restamp(frames, 10, frames[10].t - 0.3)
    outs, s = run(frames)
    assert counts(s) == {"received": 20, "accepted": 19, "dropped_out_of_order": 1, "time_outliers": 1}


def test_one_stamp_ahead_within_the_limit_is_a_gap_and_the_stream_re_anchors_after_it() -> None:
    # 0.3 s ahead is a plausible gap, so it is accepted; the frames after it are then behind it, agree among
    # themselves, and re-anchor the stream on the third (the old rules dropped 0.3 s of frames)
    frames = stream(20)
    restamp(frames, 10, frames[10].t + 0.3)
    outs, s = run(frames)
    assert [k for k, o in enumerate(outs) if o is None] == [11, 12]
    assert counts(s) == {
        "received": 20,
        "accepted": 18,
        "dropped_out_of_order": 2,
        "time_re_anchors": 1,
        "stale_frames": 1,  # frame 10, 0.33 s after frame 9
    }
    ts = accepted_times(outs)
    assert all(b - a > 0 for a, b in zip(ts, ts[1:], strict=False))
    # shifted to continue the stream: frame 11 one frame interval after the (early) frame 10
    assert outs[13] is not None and outs[13].frame.t == pytest.approx(frames[10].t + 3 / 30)
    old, s_old = run(frames, OLD_RULES)
    assert s_old.accepted == 11  # before: the 9 frames of those 0.3 s were lost


def test_far_first_stamp_re_anchors_after_three_frames() -> None:
    frames = stream(20)
    restamp(frames, 0, 1e6)
    outs, s = run(frames)
    assert [k for k, o in enumerate(outs) if o is None] == [1, 2]
    assert counts(s) == {"received": 20, "accepted": 18, "dropped_time_jump": 2, "time_re_anchors": 1}
    ts = accepted_times(outs)
    assert ts[0] == 1e6
    # the stream goes on from the first frame, one frame interval (the new clock's) per frame
    np.testing.assert_allclose(ts[1:], 1e6 + np.arange(3, 20) / 30, rtol=0, atol=1e-6)
    _, s_old = run(frames, OLD_RULES)
    assert s_old.accepted == 1  # before: everything after the first frame was out of order


@pytest.mark.parametrize("jump", [2.0, 1e3, 1e6])
def test_clock_jumping_ahead_for_good_re_anchors_and_keeps_the_gap(jump: float) -> None:
    # also a real gap (the tracker lost the person for 2 s): it costs two frames
    frames = stream(40)
    for k in range(20, 40):
        restamp(frames, k, frames[k].t + jump)
    outs, s = run(frames)
    assert [k for k, o in enumerate(outs) if o is None] == [20, 21]
    assert counts(s) == {
        "received": 40,
        "accepted": 38,
        "dropped_time_jump": 2,
        "time_re_anchors": 1,
        "stale_frames": 1,
    }
    assert accepted_times(outs) == [f.t for k, f in enumerate(frames) if k not in (20, 21)]
    assert outs[22] is not None and outs[22].stale and outs[22].gap_s == pytest.approx(jump + 3 / 30)
    assert outs[23] is not None and not outs[23].stale


@pytest.mark.parametrize(("to", "counter"), [(0.0, "dropped_time_jump"), (-5e5, "dropped_time_jump"),
                                             (0.9, "dropped_out_of_order")])  # fmt: skip
def test_clock_reset_re_anchors_and_the_stream_goes_on(to: float, counter: str) -> None:
    # from frame 40 (t = 1.33 s) on, the clock restarts at ``to``; back by 0.43 s (< T) is out of order
    frames = stream(60)
    for k in range(40, 60):
        restamp(frames, k, to + (k - 40) / 30)
    outs, s = run(frames)
    assert [k for k, o in enumerate(outs) if o is None] == [40, 41]
    assert counts(s) == {"received": 60, "accepted": 58, counter: 2, "time_re_anchors": 1}
    # shifted onto the old base: as if the clock had not been reset
    np.testing.assert_allclose(accepted_times(outs), [k / 30 for k in range(60) if k not in (40, 41)], atol=1e-9)
    assert all(o is None or not o.stale for o in outs)
    _, s_old = run(frames, OLD_RULES)
    assert s_old.accepted == {0.9: 47}.get(to, 40)  # before: dropped until the new clock caught up, if ever


def test_two_glitched_stamps_in_a_row_are_both_outliers() -> None:
    frames = stream(20)
    restamp(frames, 10, 1e6)
    restamp(frames, 11, 5e5)  # behind the first: agrees with neither, a new candidate
    outs, s = run(frames)
    assert counts(s) == {"received": 20, "accepted": 18, "dropped_time_jump": 2, "time_outliers": 2}
    frames = stream(20)
    restamp(frames, 10, 1e6)
    restamp(frames, 11, 2e6)  # after it: agrees, but two are not enough
    outs, s = run(frames)
    assert counts(s) == {"received": 20, "accepted": 18, "dropped_time_jump": 2, "time_outliers": 2}


def test_three_glitched_stamps_that_agree_re_anchor_and_the_stream_re_anchors_back() -> None:
    frames = stream(30)
    for k in (10, 11, 12):
        restamp(frames, k, 1e6 + k / 30)
    outs, s = run(frames)
    assert [k for k, o in enumerate(outs) if o is None] == [10, 11, 13, 14]
    assert counts(s) == {
        "received": 30,
        "accepted": 26,
        "dropped_time_jump": 4,
        "time_re_anchors": 2,
        "stale_frames": 1,
    }
    ts = accepted_times(outs)
    assert all(b - a > 0 for a, b in zip(ts, ts[1:], strict=False))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e300, -2 * MAX_ABS_TIME_S])
def test_bad_stamps_are_dropped_and_leave_the_candidate_alone(bad: float) -> None:
    frames = stream(20)
    restamp(frames, 5, bad)
    restamp(frames, 10, 1e6)
    restamp(frames, 11, bad)
    outs, s = run(frames)
    assert counts(s) == {
        "received": 20,
        "accepted": 17,
        "dropped_bad_time": 2,
        "dropped_time_jump": 1,
        "time_outliers": 1,
    }
    # a bad stamp inside a clock reset does not break the evidence
    frames = stream(40)
    for k in range(20, 40):
        restamp(frames, k, (k - 20) / 30 - 5.0)
    restamp(frames, 21, bad)
    outs, s = run(frames)
    assert [k for k, o in enumerate(outs) if o is None] == [20, 21, 22]
    assert counts(s) == {"received": 40, "accepted": 37, "dropped_bad_time": 1, "dropped_time_jump": 2,
                         "time_re_anchors": 1}  # fmt: skip


def test_duplicates_of_the_stream_or_of_the_candidate_are_no_evidence() -> None:
    f = stream(20)
    frames = [*f[:10], f[9], arm(1e6, 10), arm(1e6, 11), *f[11:]]  # f9 twice; the candidate twice
    outs, s = run(frames)
    assert counts(s) == {
        "received": 22,
        "accepted": 19,
        "dropped_duplicate": 2,
        "dropped_time_jump": 1,
        "time_outliers": 1,
    }
    assert accepted_times(outs) == [x.t for x in f if x.t < 1.0 and x is not f[10]]


def test_empty_frames_are_no_evidence() -> None:
    frames = stream(40)
    for k in range(20, 40):
        restamp(frames, k, (k - 20) / 30 - 5.0)
    frames[21] = arm(frames[21].t, 21, shift=np.full((4, 3), np.nan))
    outs, s = run(frames)
    assert [k for k, o in enumerate(outs) if o is None] == [20, 21, 22]
    assert counts(s) == {"received": 40, "accepted": 37, "dropped_empty": 1, "dropped_time_jump": 2,
                         "time_re_anchors": 1}  # fmt: skip


def test_reset_forgets_the_time_base_and_the_candidates() -> None:
    c = StreamCleaner()
    frames = stream(40)
    for k in range(20, 40):
        restamp(frames, k, (k - 20) / 30 - 5.0)
    for f in frames:
        c.step(f)
    c.step(arm(1e6))  # a pending candidate
    c.reset()
    out = c.step(arm(0.0))
    assert out is not None and out.frame.t == 0.0 and out.gap_s == 0.0
    out = c.step(arm(1 / 30, 1))
    assert out is not None and out.frame.t == 1 / 30
    assert counts(c.stats) == {"received": 2, "accepted": 2}


# ------------------------------------------------------------------------------------------------ positions


@pytest.mark.parametrize(("joints", "by"), [([WRIST], 50.0), ([WRIST], 1e300), (range(4), 50.0)])
def test_wild_first_frame_re_anchors_the_joints_on_the_third_frame(joints: Sequence[int], by: float) -> None:
    frames = stream(20)
    move(frames, 0, joints, by)
    outs, s = run(frames)
    n = len(joints)
    assert counts(s) == {
        "received": 20,
        "accepted": 20,
        "jumps_rejected": 2 * n,
        "joints_held": 2 * n,
        "position_re_anchors": n,
    }
    for k in (1, 2):  # held at the wild position, K - 1 = 2 frames
        o = outs[k]
        assert o is not None and all(o.held[j] for j in joints)
    for k in range(3, 20):  # from the third frame on: what the tracker says
        o = outs[k]
        assert o is not None and not o.held.any()
        np.testing.assert_array_equal(o.frame.xyz, frames[k].xyz)
    _, s_old = run(frames, OLD_RULES)
    assert s_old.jumps_rejected == 19 * n  # before: never again


@pytest.mark.parametrize(("joints", "by"), [([WRIST], 50.0), ([WRIST], -1e300), (range(4), 50.0)])
def test_wild_frame_in_the_middle_is_an_outlier(joints: Sequence[int], by: float) -> None:
    frames = stream(20)
    move(frames, 10, joints, by)
    outs, s = run(frames)
    n = len(joints)
    assert counts(s) == {
        "received": 20,
        "accepted": 20,
        "jumps_rejected": n,
        "joints_held": n,
        "position_outliers": n,
    }
    o = outs[10]
    assert o is not None and all(o.held[j] for j in joints)
    np.testing.assert_array_equal(o.frame.xyz[list(joints)], frames[9].xyz[list(joints)])


@pytest.mark.parametrize("joints", [[WRIST], list(range(4))])
def test_a_joint_that_teleports_and_stays_is_the_new_truth_after_three_frames(joints: list[int]) -> None:
    frames = stream(30)
    for k in range(10, 30):
        move(frames, k, joints, 0.8)  # another body picked up 0.8 m away, say
    outs, s = run(frames)
    n = len(joints)
    assert counts(s) == {
        "received": 30,
        "accepted": 30,
        "jumps_rejected": 2 * n,
        "joints_held": 2 * n,
        "position_re_anchors": n,
    }
    for k in range(12, 30):
        o = outs[k]
        assert o is not None and not o.held.any()
        np.testing.assert_array_equal(o.frame.xyz, frames[k].xyz)


def test_positions_that_do_not_agree_among_themselves_never_re_anchor() -> None:
    frames = stream(30)
    for i, k in enumerate(range(10, 15)):  # five wild frames in a row, each somewhere else
        move(frames, k, [WRIST], 10.0 * (i + 1))
    for k in (20, 22, 24):  # a flicker: wild, real, wild, real, wild
        move(frames, k, [WRIST], 5.0)
    outs, s = run(frames)
    assert counts(s) == {"received": 30, "accepted": 30, "jumps_rejected": 8, "joints_held": 8,
                         "position_outliers": 8}  # fmt: skip


# ------------------------------------------------------------------------------------------------ fuzzing

# A clean stream: a rate, per frame a jitter of the interval (+-10 %) and how many intervals pass (mostly 1, up to
# 4: lost frames), a move well under the speed limit, some joints unseen, some frames empty.
clean_items = st.tuples(
    st.floats(-0.1, 0.1),
    st.sampled_from([1, 1, 1, 1, 1, 1, 2, 3, 4]),
    st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3),
    st.lists(st.sampled_from([True] * 9 + [False]), min_size=4, max_size=4),
    st.sampled_from([False] * 15 + [True]),
)
clean_streams = st.tuples(st.sampled_from([10.0, 15.0, 20.0, 30.0, 60.0]), st.lists(clean_items, max_size=60))


def build_clean(rate: float, items: list[Any], policy: GapPolicy) -> list[PoseFrame]:
    """Frames of a plausible stream: each joint moves at most half the speed limit between frames, and no two
    accepted frames are more than 7 intervals apart (far from the time-jump limit, 10)."""
    out, t, pos = [], 0.0, np.array([(0.1 * i, 0.3, 1.0) for i in range(4)])
    since = 0  # intervals since the last frame with a joint in it
    for jitter, n, move_dir, seen, empty in items:
        dt = n * (1 + jitter) / rate
        t += dt
        step = np.asarray(move_dir) / max(1.0, float(np.linalg.norm(move_dir)))  # |step| <= 1
        pos = pos + 0.5 * policy.max_joint_speed * dt * step
        since += n
        if since > 4:
            empty = False
        valid = np.asarray(seen) & (not empty)
        if valid.any():
            since = 0
        out.append(PoseFrame(t, ARM, np.where(valid[:, None], pos, np.nan), valid))
    return out


@settings(max_examples=150, deadline=None)
@given(clean_streams)
def test_a_clean_stream_passes_unchanged(stream_: tuple[float, list[Any]]) -> None:
    rate, items = stream_
    policy = GapPolicy()
    frames = build_clean(rate, items, policy)
    outs, s = run(frames, policy)
    old, s_old = run(frames, OLD_RULES)
    for f, o, o_old in zip(frames, outs, old, strict=True):
        assert (o is None) == (not f.valid.any())  # only the empty frames are dropped
        if o is None:
            continue
        assert o_old is not None and o.frame.t == f.t == o_old.frame.t  # bit for bit
        np.testing.assert_array_equal(o.frame.xyz[f.valid], f.xyz[f.valid])
        np.testing.assert_array_equal(o.frame.xyz, o_old.frame.xyz)
        np.testing.assert_array_equal(o.held, o_old.held)
        assert (o.stale, o.gap_s) == (o_old.stale, o_old.gap_s)
    assert s == s_old
    assert s.dropped == s.dropped_empty and s.jumps_rejected == 0
    assert s.time_outliers == s.time_re_anchors == s.position_outliers == s.position_re_anchors == 0


# Glitches: (where, kind, size). Kinds: 0 one stamp off, 1 a bad stamp, 2 a repeated frame, 3 an empty frame,
# 4 NaN joints, 5 one wild joint, 6 a wild frame, 7 the clock jumps or resets for good, 8 a joint teleports for
# good, 9 not a frame, 10 huge positions everywhere.
STAMP_OFF = [0.3, -0.3, 1.5, -1.5, 10.0, -10.0, 1e6, -1e6, 1e9, -1e9]
BAD_STAMPS = [math.nan, math.inf, -math.inf, 1e300, -1e11, 2e10]
WILD = [50.0, -50.0, 1e6, 1e300, -1e300, 1e308]
glitches = st.lists(st.tuples(st.integers(0, 59), st.integers(0, 10), st.integers(0, 9)), max_size=8)


def apply_glitches(frames: list[PoseFrame], todo: list[tuple[int, int, int]]) -> list[Any]:
    out: list[Any] = list(frames)
    for where, kind, size in sorted(todo):
        if not out or where >= len(out):
            continue
        f = out[where]
        if not isinstance(f, PoseFrame):
            continue
        xyz = f.xyz.copy()
        if kind == 0:
            out[where] = PoseFrame(f.t + STAMP_OFF[size], ARM, xyz, f.valid)
        elif kind == 1:
            out[where] = PoseFrame(BAD_STAMPS[size % len(BAD_STAMPS)], ARM, xyz, f.valid)
        elif kind == 2:
            out.insert(where, f)
        elif kind == 3:
            out[where] = PoseFrame(f.t, ARM, np.full((4, 3), np.nan), np.zeros(4, bool))
        elif kind == 4:
            xyz[[j for j in range(4) if (size >> j) & 1]] = np.nan
            out[where] = PoseFrame(f.t, ARM, xyz, f.valid)
        elif kind in (5, 6):
            with np.errstate(over="ignore"):  # 1e308 + 1e308: inf, so not valid
                xyz[[size % 4] if kind == 5 else slice(None)] += WILD[size % len(WILD)]
            out[where] = PoseFrame(f.t, ARM, xyz, f.valid)
        elif kind == 7:
            shift = [0.3, -0.3, 1.0, -1.0, 100.0, -100.0, 1e6, -1e6, -f.t, -f.t - 5.0][size]
            out[where:] = [PoseFrame(g.t + shift, ARM, g.xyz, g.valid) if isinstance(g, PoseFrame) else g
                           for g in out[where:]]  # fmt: skip
        elif kind == 8:
            j, by = size % 4, [0.5, 5.0, -30.0][size % 3]
            for i in range(where, len(out)):
                g = out[i]
                if isinstance(g, PoseFrame):
                    moved = g.xyz.copy()
                    moved[j] += by
                    out[i] = PoseFrame(g.t, ARM, moved, g.valid)
        elif kind == 9:
            out[where] = ["junk", None, 3.0, np.zeros((4, 3))][size % 4]
        else:
            out[where] = PoseFrame(f.t, ARM, np.full((4, 3), 1e308 * (1 if size % 2 else -1)), f.valid)
    return out


DROPS = [f.name for f in fields(StreamStats) if f.name.startswith("dropped_")]


def check_stream(frames: list[Any], policy: GapPolicy) -> tuple[list[CleanedFrame | None], StreamStats]:
    """Run the cleaner, checking after every frame that it was accepted or counted, and what it let through."""
    c = StreamCleaner(policy)
    outs: list[CleanedFrame | None] = []
    observed: dict[str, tuple[np.ndarray, float]] = {}  # last passed-through position and time per joint
    t_prev: float | None = None
    before = c.stats
    for f in frames:
        o = c.step(f)  # never raises
        after = c.stats
        outs.append(o)
        assert after.received == before.received + 1 == after.accepted + after.dropped
        changed = [d for d in DROPS if getattr(after, d) != getattr(before, d)]
        if o is None:
            assert after.accepted == before.accepted and len(changed) == 1  # counted, once
            assert getattr(after, changed[0]) == getattr(before, changed[0]) + 1
        else:
            assert isinstance(f, PoseFrame) and o.frame.joints == f.joints
            assert after.accepted == before.accepted + 1 and not changed
            t = o.frame.t
            assert math.isfinite(t) and abs(t) < math.inf
            if t_prev is not None:
                assert t - t_prev >= policy.min_dt  # strictly increasing
                assert o.gap_s == t - t_prev
            re_anchored = 0
            for i, j in enumerate(f.joints):
                if o.held[i]:
                    p, t_obs = observed[j]
                    assert t - t_obs <= policy.hold_s
                    np.testing.assert_array_equal(o.frame.xyz[i], p)
                elif o.frame.valid[i]:
                    np.testing.assert_array_equal(o.frame.xyz[i], f.xyz[i])  # nothing invented
                    if j in observed:
                        p, t_obs = observed[j]
                        with np.errstate(over="ignore", invalid="ignore"):
                            jumped = not np.linalg.norm(o.frame.xyz[i] - p) <= policy.max_joint_speed * (t - t_obs)
                        re_anchored += int(jumped)
                    observed[j] = (o.frame.xyz[i].copy(), t)
                else:
                    assert not f.valid[i] or j in observed  # a valid joint is dropped only as a jump
            assert after.position_re_anchors - before.position_re_anchors == re_anchored
            missing = any(o.frame.position(j) is None for j in policy.required_joints)
            assert o.stale == (o.gap_s > policy.stale_after_s or missing)
            t_prev = t
        before = after
    s = c.stats
    k = policy.reanchor_frames
    # every stamp off the base ends as an outlier, in a re-anchor, or is still pending (at most K - 1)
    pending_t = s.dropped_out_of_order + s.dropped_time_jump - s.time_outliers - (k - 1) * s.time_re_anchors
    assert 0 <= pending_t <= k - 1
    pending_p = s.jumps_rejected - s.position_outliers - (k - 1) * s.position_re_anchors
    assert 0 <= pending_p <= (k - 1) * len(ARM)
    return outs, s


@settings(max_examples=200, deadline=None)
@given(clean_streams, glitches)
def test_any_glitched_stream_never_raises_and_every_frame_is_accepted_or_counted(
    stream_: tuple[float, list[Any]], todo: list[tuple[int, int, int]]
) -> None:
    rate, items = stream_
    policy = GapPolicy()
    check_stream(apply_glitches(build_clean(rate, items, policy), todo), policy)


class _PerJointOnly(StreamCleaner):
    """The cleaner with its whole-frame path off: every frame through the per-joint rules."""

    def step(self, frame: object) -> CleanedFrame | None:
        self._last_known()  # forget the last whole frame (written into the per-joint state)
        return super().step(frame)


@settings(max_examples=200, deadline=None)
@given(clean_streams, glitches, st.sampled_from([GapPolicy(), GapPolicy(max_joint_speed=math.inf)]))
def test_the_whole_frame_path_is_the_per_joint_rules(
    stream_: tuple[float, list[Any]], todo: list[tuple[int, int, int]], policy: GapPolicy
) -> None:
    """Frames whose every joint was seen in the last one are checked at once (the loop's common case): the same
    cleaned frames, holds, staleness and counters as the per-joint rules give, on any glitched stream."""
    rate, items = stream_
    frames = apply_glitches(build_clean(rate, items, GapPolicy()), todo)
    fast, slow = StreamCleaner(policy), _PerJointOnly(policy)
    for f in frames:
        a, b = fast.step(f), slow.step(f)
        assert (a is None) == (b is None)
        if a is not None and b is not None:
            assert a.frame.t == b.frame.t and a.stale == b.stale and a.gap_s == b.gap_s
            assert np.array_equal(a.frame.xyz, b.frame.xyz, equal_nan=True) and np.array_equal(a.held, b.held)
            assert np.array_equal(a.frame.valid, b.frame.valid)
        t = f.t + 0.2 if isinstance(f, PoseFrame) and isinstance(f.t, float) else 0.0
        assert fast.is_stale(t) == slow.is_stale(t)
        assert fast.stats == slow.stats


@settings(max_examples=200, deadline=None)
@given(clean_streams, st.tuples(st.integers(0, 59), st.integers(0, 10), st.integers(0, 9)))
def test_one_glitch_of_any_kind_costs_at_most_three_frames(
    stream_: tuple[float, list[Any]], glitch: tuple[int, int, int]
) -> None:
    rate, items = stream_
    policy = GapPolicy()
    clean = build_clean(rate, items, policy)
    glitched = apply_glitches(clean, [glitch])
    outs, _ = check_stream(glitched, policy)
    kept = sum(1 for f, o in zip(glitched, outs, strict=True) if o is not None and isinstance(f, PoseFrame))
    lost = sum(bool(f.valid.any()) for f in clean) - kept  # the clean stream loses none (test above)
    assert lost <= K  # the glitched frame and at most K - 1 = 2 more


# ------------------------------------------------------------------------------- the must-show: a real trial


@pytest.fixture(scope="module")
def trial():  # type: ignore[no-untyped-def]
    from workmate.scene import load_scene
    from workmate.sim import SUBJECTS, KinectConfig
    from workmate.sim.trials import simulate_sensed
    from workmate.task import load_task

    task, scene = load_task("desktop_assembly"), load_scene("desktop_cell")
    return task, scene, simulate_sensed(task, scene, SUBJECTS[0], 3, (7, 7, 7), KinectConfig())


def recognize(trial, frames: list[PoseFrame], gaps: GapPolicy | None = None):  # type: ignore[no-untyped-def]
    """Motion accuracy over all the trial's frames (a dropped frame counts as wrong), the final best plan, the
    stream's counters."""
    from workmate.recognition.motion import default_motion_model
    from workmate.recognition.recognizer import Recognizer, RecognizerConfig

    task, scene, sensed = trial
    config = RecognizerConfig() if gaps is None else RecognizerConfig(gaps=gaps)
    rec = Recognizer(task, scene.object_positions, default_motion_model(), config, handover=scene.handover)
    correct, best = 0, None
    for k, f in enumerate(frames):
        out = rec.step(f, {o: p[k] for o, p in sensed.object_positions.items()})
        if out is not None:
            correct += int(out.motion == str(sensed.motion[k]))
            best = out.tasks[0].plan.best
    return correct / len(frames), best, rec.stats


@pytest.fixture(scope="module")
def clean_run(trial):  # type: ignore[no-untyped-def]
    sensed = trial[2]
    return recognize(trial, [sensed.pose_frame(k) for k in range(len(sensed))])


def _glitched(sensed, kind: str) -> list[PoseFrame]:  # type: ignore[no-untyped-def]
    frames = [sensed.pose_frame(k) for k in range(len(sensed))]
    k0 = len(frames) // 3
    if kind == "far-future stamp":
        restamp(frames, k0, frames[k0].t + 1e6)
    elif kind == "far-past stamp":
        restamp(frames, k0, frames[k0].t - 1e6)
    elif kind == "clock reset":
        t0 = frames[k0].t
        for k in range(k0, len(frames)):
            restamp(frames, k, frames[k].t - t0)
    elif kind == "wild first frame":
        f = frames[0]
        xyz = f.xyz.copy()
        xyz[f.joints.index("wrist_right")] = (50.0, 50.0, 50.0)
        frames[0] = PoseFrame(f.t, f.joints, xyz, f.valid)
    return frames


@pytest.mark.parametrize("kind", ["far-future stamp", "wild first frame", "far-past stamp", "clock reset"])
def test_a_glitch_in_a_real_recording_keeps_its_accuracy_and_plan(trial, clean_run, kind: str) -> None:  # type: ignore[no-untyped-def]
    acc_clean, best_clean, s_clean = clean_run
    assert acc_clean > 0.9 and best_clean == 3  # the trial follows P4, and is recognized
    frames = _glitched(trial[2], kind)
    acc, best, s = recognize(trial, frames)
    assert abs(acc - acc_clean) <= 0.02
    assert best == best_clean
    if kind == "wild first frame":
        assert s.accepted == s_clean.accepted and s.position_re_anchors == 1
    elif kind == "clock reset":
        assert s.accepted == s_clean.accepted - 2 and s.time_re_anchors == 1
    else:
        assert s.accepted == s_clean.accepted - 1 and s.time_outliers == s.dropped_time_jump == 1
    if kind in ("far-future stamp", "wild first frame", "clock reset"):
        # the same recording under the rules before re-anchoring: the glitch ruined it (this test can fail)
        acc_old, _, _ = recognize(trial, frames, OLD_RULES)
        assert acc_old < acc_clean - 0.3

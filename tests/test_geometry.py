"""Tests for workmate.control.geometry: exact segment and capsule distances, gradients, all-pairs minimum, skeletons."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from workmate.control.geometry import (
    Capsule,
    CapsuleArray,
    HumanRadii,
    capsule_distance,
    capsule_distance_matrix,
    human_capsules,
    min_capsule_distance,
    segment_distance,
    stack_capsules,
)
from workmate.errors import ConfigError

F = npt.NDArray[np.float64]
N_SAMPLES = 301  # brute force: points per segment


def _unit(rng: np.random.Generator) -> F:
    v = rng.normal(size=3)
    return v / np.linalg.norm(v)


def _pairs(rng: np.random.Generator) -> tuple[list[tuple[F, F, F, F]], list[str]]:
    """500 pairs: general, parallel, crossing, collinear-overlapping, zero-length."""
    pairs: list[tuple[F, F, F, F]] = []
    kinds: list[str] = []
    for _ in range(300):
        a, b, c, d = rng.uniform(-1, 1, size=(4, 3))
        pairs.append((a, b, c, d))
        kinds.append("general")
    for _ in range(50):  # parallel and antiparallel, offset, various overlaps along the axis
        u = _unit(rng)
        p1 = rng.uniform(-1, 1, 3)
        p2 = p1 + rng.uniform(-0.5, 0.5, 3)
        pairs.append((p1, p1 + rng.uniform(0.1, 1.5) * u, p2, p2 + rng.uniform(-1.5, 1.5) * u))
        kinds.append("parallel")
    for _ in range(50):  # crossing: both segments pass through X
        x = rng.uniform(-1, 1, 3)
        u, v = _unit(rng), _unit(rng)
        s0, t0 = rng.uniform(0, 1, 2)
        l1, l2 = rng.uniform(0.2, 1.5, 2)
        pairs.append((x - s0 * l1 * u, x + (1 - s0) * l1 * u, x - t0 * l2 * v, x + (1 - t0) * l2 * v))
        kinds.append("crossing")
    for _ in range(50):  # collinear and overlapping
        u = _unit(rng)
        o = rng.uniform(-1, 1, 3)
        a0, a1 = sorted(rng.uniform(-1, 1, 2))
        b0 = rng.uniform(a0, a1)
        b1 = rng.uniform(-1, 1)
        pairs.append((o + a0 * u, o + a1 * u, o + b0 * u, o + b1 * u))
        kinds.append("collinear")
    for k in range(50):  # zero-length: first, second or both
        p1, q1, p2, q2 = rng.uniform(-1, 1, size=(4, 3))
        if k % 3 in (0, 2):
            q1 = p1.copy()
        if k % 3 in (1, 2):
            q2 = p2.copy()
        pairs.append((p1, q1, p2, q2))
        kinds.append("zero-length")
    return pairs, kinds


def _brute(p1: F, q1: F, p2: F, q2: F) -> tuple[float, float]:
    """Minimum over a dense grid of both segments, and its resolution bound (h1 + h2) / 2."""
    u = np.linspace(0.0, 1.0, N_SAMPLES)[:, None]
    a = p1 + u * (q1 - p1)
    b = p2 + u * (q2 - p2)
    dmin = float(np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(-1).min()))
    h = (np.linalg.norm(q1 - p1) + np.linalg.norm(q2 - p2)) / (N_SAMPLES - 1)
    return dmin, float(h / 2)


def _point_segment(x: F, p: F, q: F) -> float:
    d = q - p
    dd = float(d @ d)
    t = 0.0 if dd == 0 else float(np.clip((x - p) @ d / dd, 0, 1))
    return float(np.linalg.norm(x - (p + t * d)))


def _exact_reference(p1: F, q1: F, p2: F, q2: F) -> float:
    """Independent exact minimum: the four endpoint-to-segment distances and the interior critical point."""
    cands = [
        _point_segment(p1, p2, q2),
        _point_segment(q1, p2, q2),
        _point_segment(p2, p1, q1),
        _point_segment(q2, p1, q1),
    ]
    d1, d2 = q1 - p1, q2 - p2
    m = np.array([[d1 @ d1, -d1 @ d2], [-d1 @ d2, d2 @ d2]])
    if np.linalg.det(m) > 1e-12 * max(1.0, float(d1 @ d1 * d2 @ d2)):
        s, t = np.linalg.solve(m, [-(d1 @ (p1 - p2)), d2 @ (p1 - p2)])
        if 0 <= s <= 1 and 0 <= t <= 1:
            cands.append(float(np.linalg.norm(p1 + s * d1 - p2 - t * d2)))
    return min(cands)


def test_segment_distance_matches_brute_force_on_500_pairs() -> None:
    rng = np.random.default_rng(20240601)
    pairs, kinds = _pairs(rng)
    P1, Q1, P2, Q2 = (np.array([p[k] for p in pairs]) for k in range(4))
    res = segment_distance(P1, Q1, P2, Q2)  # vectorized over all 500 at once
    assert res.d.shape == (500,)
    assert np.all((res.s >= 0) & (res.s <= 1) & (res.t >= 0) & (res.t <= 1))
    np.testing.assert_allclose(res.c1, P1 + res.s[:, None] * (Q1 - P1), atol=1e-15)
    np.testing.assert_allclose(res.c2, P2 + res.t[:, None] * (Q2 - P2), atol=1e-15)
    np.testing.assert_allclose(res.d, np.linalg.norm(res.c1 - res.c2, axis=1), atol=1e-15)
    for k, (pair, kind) in enumerate(zip(pairs, kinds, strict=True)):
        brute, h = _brute(*pair)
        d = float(res.d[k])
        # The exact minimum never exceeds any sampled distance, and the grid is within h of the true minimizers.
        assert d <= brute + 1e-12, (k, kind, d, brute)
        assert brute - d <= h + 1e-12, (k, kind, d, brute, h)
        assert abs(d - _exact_reference(*pair)) <= 1e-9, (k, kind)
        if kind in ("crossing", "collinear"):
            assert d <= 1e-12, (k, kind, d)


def test_segment_distance_known_values() -> None:
    z = np.zeros(3)
    ex, ey, ez = np.eye(3)
    # Skew perpendicular segments one metre apart along z.
    r = segment_distance(-ex, ex, ez - ey, ez + ey)
    assert r.d == pytest.approx(1.0) and r.s == pytest.approx(0.5) and r.t == pytest.approx(0.5)
    # Parallel, offset 2 m, disjoint along the axis by 1 m: distance sqrt(5).
    r = segment_distance(z, ex, 2 * ey + 2 * ex, 2 * ey + 3 * ex)
    assert r.d == pytest.approx(np.sqrt(5.0))
    assert (float(r.s), float(r.t)) == pytest.approx((1.0, 0.0))
    # Point to point.
    r = segment_distance(z, z, ex, ex)
    assert r.d == pytest.approx(1.0) and r.s == 0 and r.t == 0


def test_capsule_distance_subtracts_radii_and_reports_penetration() -> None:
    ex, ey, ez = np.eye(3)
    r = capsule_distance(-ex, ex, 0.2, ez - ey, ez + ey, 0.3)
    assert float(r.d) == pytest.approx(0.5)
    np.testing.assert_allclose(r.n, -ez, atol=1e-15)  # from segment 2 (z = 1) to segment 1 (z = 0)
    r = capsule_distance(-ex, ex, 0.6, ez - ey, ez + ey, 0.6)
    assert float(r.d) == pytest.approx(-0.2)


def test_gradient_matches_central_finite_differences() -> None:
    rng = np.random.default_rng(7)
    h = 1e-6
    checked = 0
    while checked < 200:
        x = rng.uniform(-1, 1, size=12)
        r1, r2 = rng.uniform(0, 0.2, 2)

        def dist(v: F, r1: float = r1, r2: float = r2) -> float:
            return float(capsule_distance(v[0:3], v[3:6], r1, v[6:9], v[9:12], r2).d)

        p1, q1, p2, q2 = x.reshape(4, 3)
        d1, d2 = q1 - p1, q2 - p2
        sin2 = 1 - (d1 @ d2) ** 2 / ((d1 @ d1) * (d2 @ d2))
        seg = segment_distance(p1, q1, p2, q2)
        if float(seg.d) < 0.05 or sin2 < 0.01:  # keep to unique, well-separated closest points
            continue
        res = capsule_distance(p1, q1, r1, p2, q2, r2)
        grad = np.concatenate([res.grad_p1, res.grad_q1, res.grad_p2, res.grad_q2])
        fd = np.array([(dist(x + h * e) - dist(x - h * e)) / (2 * h) for e in np.eye(12)])
        np.testing.assert_allclose(grad, fd, atol=1e-6, rtol=0)
        checked += 1


def test_gradient_is_zero_where_closest_points_coincide() -> None:
    ex, ey = np.eye(3)[:2]
    r = capsule_distance(-ex, ex, 0.1, -ey, ey, 0.1)  # crossing at the origin
    assert float(r.d) == pytest.approx(-0.2)
    for g in (r.n, r.grad_p1, r.grad_q1, r.grad_p2, r.grad_q2):
        np.testing.assert_array_equal(g, np.zeros(3))


coord = st.one_of(
    st.integers(-2, 2).map(float),  # a coarse grid makes coincident, parallel and zero-length cases common
    st.floats(-10.0, 10.0, allow_nan=False),
    st.sampled_from([0.0, 1e-13, -1e-13, 1e-300, 5e-324]),
)
point = st.tuples(coord, coord, coord).map(lambda v: np.array(v, dtype=np.float64))


@settings(max_examples=400, deadline=None)
@given(p1=point, q1=point, p2=point, q2=point, same1=st.booleans(), same2=st.booleans())
@example(  # nearly parallel segments sharing an endpoint: found by CI, d = 2.4e-9 m where 0 is exact
    p1=np.array([0.0, 1e-6, 2.0]),
    q1=np.array([1.0, 2.0, 0.0]),
    p2=np.array([0.0, 0.0, 2.0]),
    q2=np.array([1.0, 2.0, 0.0]),
    same1=False,
    same2=False,
)
def test_no_nan_for_degenerate_input(p1: F, q1: F, p2: F, q2: F, same1: bool, same2: bool) -> None:
    if same1:
        q1 = p1.copy()
    if same2:
        q2 = p2.copy()
    with np.errstate(divide="raise", invalid="raise", over="raise", under="ignore"):
        res = capsule_distance(p1, q1, 0.1, p2, q2, 0.05)
    for v in res:
        assert np.all(np.isfinite(v))
    assert 0 <= float(res.s) <= 1 and 0 <= float(res.t) <= 1
    seg_d = float(res.d) + 0.15
    # Never more than any endpoint-to-segment distance (the exact minimum is at most each of them).
    ub = min(
        _point_segment(p1, p2, q2), _point_segment(q1, p2, q2), _point_segment(p2, p1, q1), _point_segment(q2, p1, q1)
    )
    # 1e-8 m: for nearly parallel segments (sin^2 of the angle ~1e-13 here) the closed form loses digits to
    # cancellation; nanometres do not matter for clearance, which is kept in centimetres.
    assert seg_d <= ub + 1e-8 * (1 + ub)
    nn = float(np.linalg.norm(res.n))
    assert nn == 0.0 or abs(nn - 1) < 1e-12
    # Symmetric in the two segments, up to rounding.
    sw = segment_distance(p2, q2, p1, q1)
    assert abs(float(sw.d) - seg_d) <= 1e-9 * (1 + seg_d)


def test_vectorized_min_equals_double_loop() -> None:
    rng = np.random.default_rng(3)
    robot = [
        Capsule(p=rng.uniform(-1, 1, 3), q=rng.uniform(-1, 1, 3), radius=rng.uniform(0, 0.1), name=f"link{i}")
        for i in range(10)
    ]
    human = [
        Capsule(p=rng.uniform(-1, 1, 3) + 1.0, q=rng.uniform(-1, 1, 3) + 1.0, radius=rng.uniform(0, 0.15))
        for _ in range(8)
    ]
    best = (np.inf, -1, -1)
    table = np.empty((10, 8))
    for i, rc in enumerate(robot):
        for j, hc in enumerate(human):
            d = float(capsule_distance(rc.p, rc.q, rc.radius, hc.p, hc.q, hc.radius).d)
            table[i, j] = d
            if d < best[0]:
                best = (d, i, j)
    np.testing.assert_allclose(capsule_distance_matrix(robot, human).d, table, rtol=0, atol=1e-15)
    m = min_capsule_distance(robot, human)
    assert (m.d_min, m.i, m.j) == pytest.approx(best)
    one = capsule_distance(robot[m.i].p, robot[m.i].q, robot[m.i].radius, human[m.j].p, human[m.j].q, 0.0)
    np.testing.assert_allclose(m.c_robot, one.c1)
    np.testing.assert_allclose(m.c_human, one.c2)
    np.testing.assert_allclose(m.n, (m.c_robot - m.c_human) / np.linalg.norm(m.c_robot - m.c_human))
    # A stacked CapsuleArray gives the same answer.
    assert min_capsule_distance(stack_capsules(robot), stack_capsules(human)).d_min == m.d_min


def test_min_capsule_distance_rejects_empty_side() -> None:
    c = Capsule(p=np.zeros(3), q=np.ones(3), radius=0.1)
    with pytest.raises(ConfigError):
        min_capsule_distance([c], [])


def test_capsule_validation() -> None:
    with pytest.raises(ConfigError):
        Capsule(p=np.zeros(3), q=np.ones(3), radius=-0.1)
    with pytest.raises(ConfigError):
        Capsule(p=np.zeros(2), q=np.ones(3), radius=0.1)
    with pytest.raises(ConfigError):
        Capsule(p=np.array([0.0, np.nan, 0.0]), q=np.ones(3), radius=0.1)
    with pytest.raises(ConfigError):
        CapsuleArray(p=np.zeros((2, 3)), q=np.zeros((2, 3)), radius=np.zeros(2), names=("a",))
    c = Capsule(p=[0, 0, 0], q=[1, 0, 0], radius=1, name="x")  # type: ignore[arg-type]
    assert c.p.dtype == np.float64 and isinstance(c.radius, float)
    arr = stack_capsules([c, c])
    assert len(arr) == 2 and arr[1].name == "x" and arr.p.shape == (2, 3)
    assert len(stack_capsules([])) == 0


SKELETON = {
    "spine_base": [0.0, 0.0, 1.0],
    "neck": [0.0, 0.0, 1.5],
    "head": [0.0, 0.0, 1.65],
    "shoulder_right": [0.2, 0.0, 1.45],
    "elbow_right": [0.45, 0.0, 1.45],
    "wrist_right": [0.7, 0.0, 1.45],
    "hand_right": [0.75, 0.0, 1.45],
    "hand_tip_right": [0.85, 0.0, 1.45],
    "shoulder_left": [-0.2, 0.0, 1.45],
    "elbow_left": [-0.2, 0.0, 1.2],
    "wrist_left": [-0.2, 0.0, 0.95],
    "hand_left": [-0.2, 0.0, 0.88],
}


def test_human_capsules_from_skeleton() -> None:
    caps = human_capsules(SKELETON)
    names = [c.name for c in caps]
    assert names == [
        "torso",
        "head",
        "upper_arm_right",
        "forearm_right",
        "hand_right",
        "upper_arm_left",
        "forearm_left",
        "hand_left",
    ]
    by = {c.name: c for c in caps}
    r = HumanRadii()
    np.testing.assert_array_equal(by["torso"].p, SKELETON["spine_base"])
    np.testing.assert_array_equal(by["torso"].q, SKELETON["neck"])
    assert by["torso"].radius == r.torso == 0.15
    np.testing.assert_array_equal(by["head"].p, by["head"].q)  # a sphere
    np.testing.assert_array_equal(by["hand_right"].q, SKELETON["hand_tip_right"])  # the tip is preferred
    np.testing.assert_array_equal(by["hand_left"].q, SKELETON["hand_left"])  # no tip: hand centre
    np.testing.assert_array_equal(by["forearm_right"].p, SKELETON["elbow_right"])
    assert by["upper_arm_left"].radius == r.upper_arm


def test_human_capsules_skip_missing_and_invalid_joints() -> None:
    sk = {k: v for k, v in SKELETON.items() if not k.endswith("_left") and k != "head"}
    sk["elbow_right"] = [np.nan, np.nan, np.nan]  # invalid Kinect joint
    caps = human_capsules(sk, radii=HumanRadii(hand=0.07))
    assert [c.name for c in caps] == ["torso", "hand_right"]
    assert caps[1].radius == 0.07
    assert human_capsules({}) == ()
    with pytest.raises(ConfigError):
        HumanRadii(torso=-1.0)
    with pytest.raises(ConfigError):
        human_capsules({"head": [0.0, 1.0]})


def test_human_and_robot_capsules_end_to_end() -> None:
    caps = human_capsules(SKELETON)
    link = Capsule(p=np.array([0.85, 0.5, 1.45]), q=np.array([0.85, 0.3, 1.45]), radius=0.05, name="tool")
    m = min_capsule_distance([link], caps)
    # The tool's near end is 0.3 m from the right fingertip: 0.3 - 0.05 - 0.05.
    assert m.d_min == pytest.approx(0.2)
    assert caps[m.j].name == "hand_right"
    np.testing.assert_allclose(m.n, [0.0, 1.0, 0.0], atol=1e-12)


def test_human_capsule_array_matches_human_capsules() -> None:
    from workmate.control.geometry import human_capsule_array
    from workmate.scene import load_scene
    from workmate.sim import SUBJECTS, simulate_worker
    from workmate.task import load_task

    task = load_task("desktop_assembly")
    tr = simulate_worker(task, task.plans[0], load_scene("desktop_cell"), SUBJECTS[0], 0)
    for xyz in (tr.xyz[40].copy(), tr.xyz[80].copy()):
        ref = stack_capsules(human_capsules({n: xyz[k] for k, n in enumerate(tr.joints)}))
        got = human_capsule_array(tr.joints, xyz)
        assert got.names == ref.names
        np.testing.assert_array_equal(got.p, ref.p)
        np.testing.assert_array_equal(got.q, ref.q)
        np.testing.assert_array_equal(got.radius, ref.radius)
        xyz[tr.joints.index("hand_tip_right")] = np.nan  # a lost joint: the hand capsule falls back to "hand"
        ref = stack_capsules(human_capsules({n: xyz[k] for k, n in enumerate(tr.joints)}))
        got = human_capsule_array(tr.joints, xyz)
        assert got.names == ref.names and np.array_equal(got.q, ref.q)
    # built without the constructor's checks (the loop's every step): equal to a checked one, and as read-only
    got = human_capsule_array(tr.joints, tr.xyz[40])
    checked = CapsuleArray(got.p, got.q, got.radius, got.names)  # the constructor's checks pass on it
    assert all(np.array_equal(getattr(got, f), getattr(checked, f)) for f in ("p", "q", "radius"))
    for a in (got.p, got.q, got.radius):
        assert not a.flags.writeable and a.dtype == np.float64 and np.isfinite(a).all()
    assert got.p.shape == got.q.shape == (len(got), 3) and (got.radius >= 0).all()
    with pytest.raises(ConfigError, match=r"xyz must be \(15, 3\) for 15 joints, got \(15, 2\)"):
        human_capsule_array(tr.joints, tr.xyz[40][:, :2])


def test_the_pairwise_kernel_gives_the_vectorized_distances() -> None:
    """capsule_distance_matrix runs a compiled pair-by-pair kernel with the vectorized form's arithmetic (on this
    project's machine bit for bit; elsewhere numpy may sum a dot product in another order, so within 1e-12):
    random segments, zero-length ones, parallel and coincident ones."""
    from workmate.control.geometry import capsule_distance

    rng = np.random.default_rng(4)
    for trial in range(400):
        n, m = int(rng.integers(1, 9)), int(rng.integers(1, 20))
        p1 = rng.normal(size=(n, 3))
        q1 = p1 + rng.normal(size=(n, 3)) * rng.choice([1.0, 1e-13, 0.0, 1e3], size=(n, 1))
        p2 = rng.normal(size=(m, 3))
        q2 = p2 + rng.normal(size=(m, 3)) * rng.choice([1.0, 1e-13, 0.0], size=(m, 1))
        if trial % 7 == 0:
            q2[0] = p2[0] + 2.5 * (q1[0] - p1[0])  # parallel
        if trial % 11 == 0:
            p2[0], q2[0] = p1[0], q1[0]  # the same segment
        robot = CapsuleArray(p1, q1, rng.uniform(0, 0.1, n), tuple(f"r{i}" for i in range(n)))
        human = CapsuleArray(p2, q2, rng.uniform(0, 0.1, m), tuple(f"h{i}" for i in range(m)))
        got = capsule_distance_matrix(robot, human)
        want = capsule_distance(p1[:, None], q1[:, None], robot.radius[:, None], p2[None], q2[None], human.radius[None])
        np.testing.assert_allclose(got.d, want.d, rtol=0, atol=1e-12)
        d1, d2 = q1 - p1, q2 - p2
        a, e, b = (d1 * d1).sum(1)[:, None], (d2 * d2).sum(1)[None], d1 @ d2.T
        clear = a * e - b * b > 1e-6 * np.maximum(a * e, 1e-30)  # not near parallel: closest points unique
        for f in ("s", "t"):
            np.testing.assert_allclose(getattr(got, f)[clear], getattr(want, f)[clear], rtol=0, atol=1e-9)
        np.testing.assert_allclose(got.c1[clear], want.c1[clear], rtol=0, atol=1e-9)


def test_concat_capsules_keeps_the_order_and_makes_a_read_only_array() -> None:
    from workmate.control.geometry import concat_capsules

    a = CapsuleArray(np.zeros((2, 3)), np.ones((2, 3)), np.array([0.1, 0.2]), ("a0", "a1"))
    b = CapsuleArray(np.full((1, 3), 2.0), np.full((1, 3), 3.0), np.array([0.3]), ("b0",))
    c = concat_capsules((a, b))
    assert c.names == ("a0", "a1", "b0") and c.radius.tolist() == [0.1, 0.2, 0.3]
    np.testing.assert_array_equal(c.p, np.vstack([a.p, b.p]))
    np.testing.assert_array_equal(c.q, np.vstack([a.q, b.q]))
    assert not (c.p.flags.writeable or c.q.flags.writeable or c.radius.flags.writeable)
    assert len(concat_capsules((a,))) == 2

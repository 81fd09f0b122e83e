"""The LR Mate 200iD/7L kinematic model: zero pose, Jacobians, the URDF (independent reader, pinocchio), limits."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from workmate.control import EfficiencyConfig, JointLimits, RobotModel, lr_mate_200id7l
from workmate.errors import ConfigError

URDF_REL = Path("robots") / "fanuc_lrmate200id7l" / "lrmate200id7l.urdf"
LINKS = ("link_1", "link_2", "link_3", "link_4", "link_5", "link_6")


def _find_urdf() -> Path | None:
    """The third-party URDF: $WORKMATE_SHARED/robots/..., else shared/robots/... in a parent of this file."""
    env = os.environ.get("WORKMATE_SHARED")
    candidates = [Path(env) / URDF_REL] if env else []
    candidates += [parent / "shared" / URDF_REL for parent in Path(__file__).resolve().parents]
    return next((c for c in candidates if c.is_file()), None)


URDF = _find_urdf()
needs_urdf = pytest.mark.skipif(
    URDF is None,
    reason="LR Mate URDF (third-party, not in the repo) absent: set WORKMATE_SHARED to the folder holding "
    "robots/fanuc_lrmate200id7l/lrmate200id7l.urdf",
)


# -- an independent URDF reader (xml.etree; origin xyz/rpy then rotation about <axis>) ----------------------------


def _rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: rotation by ``angle`` about the unit ``axis``."""
    k = axis / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    ex, ey, ez = np.eye(3)
    return _rot_axis(ez, y) @ _rot_axis(ey, p) @ _rot_axis(ex, r)


class UrdfChain:
    """The serial chain base_link -> link_6 of a URDF, read with xml.etree."""

    def __init__(self, path: Path) -> None:
        root = ET.parse(path).getroot()
        by_child = {j.find("child").get("link"): j for j in root.iter("joint")}  # type: ignore[union-attr]
        chain = []
        link = "link_6"
        while link in by_child:
            chain.append(by_child[link])
            link = by_child[link].find("parent").get("link")  # type: ignore[union-attr]
        assert link == "base_link"
        self.joints = chain[::-1]
        self.names = [j.find("child").get("link") for j in self.joints]  # type: ignore[union-attr]
        self.origins, self.axes, self.lower, self.upper, self.velocity = [], [], [], [], []
        for j in self.joints:
            T = np.eye(4)
            o = j.find("origin")
            T[:3, :3] = _rpy(*map(float, o.get("rpy", "0 0 0").split()))  # type: ignore[union-attr]
            T[:3, 3] = [float(x) for x in o.get("xyz", "0 0 0").split()]  # type: ignore[union-attr]
            self.origins.append(T)
            self.axes.append(np.array([float(x) for x in j.find("axis").get("xyz").split()]))  # type: ignore[union-attr]
            lim = j.find("limit")
            self.lower.append(float(lim.get("lower")))  # type: ignore[union-attr, arg-type]
            self.upper.append(float(lim.get("upper")))  # type: ignore[union-attr, arg-type]
            self.velocity.append(float(lim.get("velocity")))  # type: ignore[union-attr, arg-type]

    def fk(self, q: np.ndarray) -> list[np.ndarray]:
        """Poses of link_1..link_6 in base_link."""
        T, out = np.eye(4), []
        for origin, axis, qi in zip(self.origins, self.axes, q, strict=True):
            R = np.eye(4)
            R[:3, :3] = _rot_axis(axis, qi)
            T = T @ origin @ R
            out.append(T)
        return out


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return lr_mate_200id7l()


@pytest.fixture(scope="module")
def urdf() -> UrdfChain:
    assert URDF is not None
    return UrdfChain(URDF)


def _random_q(rng: np.random.Generator, robot: RobotModel, n: int) -> np.ndarray:
    return rng.uniform(robot.limits.q_min, robot.limits.q_max, size=(n, 6))


# -- zero pose, frames ------------------------------------------------------------------------------------------


def test_flange_at_zero_angles(robot: RobotModel) -> None:
    T = robot.flange(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [0.55, 0.0, 0.805], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    # every link frame is parallel to base_link at q = 0, with its origin at the joint
    P = robot.fk(np.zeros(6))
    np.testing.assert_allclose(P[:, :3, :3], np.tile(np.eye(3), (7, 1, 1)), atol=1e-12)
    np.testing.assert_allclose(P[1, :3, 3], [0.0, 0.0, 0.33], atol=1e-12)  # d1 measured from base_link
    np.testing.assert_allclose(P[5, :3, 3], [0.47, 0.0, 0.805], atol=1e-12)  # wrist centre


def test_base_pose_moves_everything(robot: RobotModel) -> None:
    c, s = np.cos(0.7), np.sin(0.7)
    base = np.array([[c, -s, 0, 1.0], [s, c, 0, -0.5], [0, 0, 1, 0.8], [0, 0, 0, 1]])
    moved = lr_mate_200id7l(base=base)
    q = np.array([0.3, -0.2, 0.5, 1.0, -0.7, 2.0])
    np.testing.assert_allclose(moved.fk(q), base @ robot.fk(q), atol=1e-12)
    T4 = base @ robot.fk(q)[4]
    p_local = np.array([0.1, 0.02, 0.0])
    np.testing.assert_allclose(moved.points(q, "link_4", p_local), T4[:3, :3] @ p_local + T4[:3, 3], atol=1e-12)
    # the Jacobian turns with the base: J_world = R_base J_base_link
    J_base = robot.jacobian(q, 6, [0.1, 0, 0])
    np.testing.assert_allclose(moved.jacobian(q, 6, [0.1, 0, 0]), base[:3, :3] @ J_base, atol=1e-12)


def test_points_shapes(robot: RobotModel) -> None:
    q = np.zeros(6)
    assert robot.points(q, 3, np.zeros((5, 3))).shape == (5, 3)
    assert robot.points(q, "link_6", [0.0, 0.0, 0.0]).shape == (3,)
    np.testing.assert_allclose(robot.points(q, "link_6", [0.1, 0.0, 0.0]), [0.65, 0.0, 0.805], atol=1e-12)
    with pytest.raises(ValueError, match="unknown link"):
        robot.points(q, "tool9", [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="outside"):
        robot.jacobian(q, 7)


# -- Jacobians against central finite differences --------------------------------------------------------------


@pytest.mark.parametrize(
    ("link", "p_local"),
    [
        (1, (0.05, 0.1, 0.0)),
        (2, (0.0, 0.05, 0.2)),
        (3, (0.02, -0.03, 0.03)),
        (4, (0.2, 0.0, 0.05)),
        (5, (0.0, 0.0, 0.0)),
        (6, (0.1, 0.03, -0.02)),
    ],
)
def test_jacobian_matches_finite_differences(robot: RobotModel, link: int, p_local: tuple[float, ...]) -> None:
    rng = np.random.default_rng(link)
    h = 1e-6
    for q in _random_q(rng, robot, 50):
        J = robot.jacobian(q, link, p_local)
        J_fd = np.empty((3, 6))
        for j in range(6):
            e = np.zeros(6)
            e[j] = h
            # dp/dq_j ~ (p(q + h e_j) - p(q - h e_j)) / 2h
            J_fd[:, j] = (robot.points(q + e, link, p_local) - robot.points(q - e, link, p_local)) / (2 * h)
        np.testing.assert_allclose(J, J_fd, atol=1e-6)
        assert np.all(J[:, link:] == 0.0)


def test_jacobian_batch_and_base(robot: RobotModel) -> None:
    q = np.array([0.1, 0.2, -0.3, 0.4, 0.5, -0.6])
    P = np.array([[0.1, 0.0, 0.0], [0.0, 0.2, 0.05], [0.0, 0.0, 0.0]])
    J = robot.jacobian(q, 4, P)
    assert J.shape == (3, 3, 6)
    for i, p in enumerate(P):
        np.testing.assert_array_equal(J[i], robot.jacobian(q, 4, p))
    assert np.all(robot.jacobian(q, 0, [1.0, 2.0, 3.0]) == 0.0)


# -- the URDF, read independently ------------------------------------------------------------------------------


@needs_urdf
def test_every_link_pose_matches_urdf(robot: RobotModel, urdf: UrdfChain) -> None:
    assert urdf.names == list(LINKS)
    rng = np.random.default_rng(0)
    q_all = rng.uniform(urdf.lower, urdf.upper, size=(100, 6))
    err_p = err_R = 0.0
    for q in q_all:
        ours = robot.fk(q)
        for i, T_urdf in enumerate(urdf.fk(q), start=1):
            err_p = max(err_p, float(np.max(np.abs(ours[i, :3, 3] - T_urdf[:3, 3]))))
            err_R = max(err_R, float(np.max(np.abs(ours[i, :3, :3] - T_urdf[:3, :3]))))
    assert err_p < 1e-9, f"max position error {err_p:.3g} m"
    assert err_R < 1e-9, f"max rotation-matrix error {err_R:.3g}"


@needs_urdf
def test_limits_are_the_urdf_numbers(robot: RobotModel, urdf: UrdfChain) -> None:
    np.testing.assert_array_equal(robot.limits.q_min, urdf.lower)
    np.testing.assert_array_equal(robot.limits.q_max, urdf.upper)
    np.testing.assert_array_equal(robot.limits.qd_max, urdf.velocity)


@needs_urdf
def test_urdf_base_frame_is_above_base_link(urdf: UrdfChain) -> None:
    """The ROS-Industrial ``base`` frame is 0.330 above ``base_link`` (a child of it), at joint 2's height."""
    assert URDF is not None
    joint = next(j for j in ET.parse(URDF).getroot().iter("joint") if j.find("child").get("link") == "base")  # type: ignore[union-attr]
    assert joint.find("parent").get("link") == "base_link"  # type: ignore[union-attr]
    assert [float(x) for x in joint.find("origin").get("xyz").split()] == [0.0, 0.0, 0.33]  # type: ignore[union-attr]


# -- pinocchio's forward kinematics (in the 'dev' and 'kin' extras) --------------------------------------------


PIN_SAMPLES = 1000
PIN_SEED = 1
PIN_SKIP_REASON = "pinocchio not installed (in the 'dev' and 'kin' extras: pip install pin)"


def _rotation_angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    """Angle of the rotation between ``Ra`` and ``Rb``, rad: ||Ra - Rb||_F = 2 sqrt(2) sin(angle / 2).

    Exact to rounding for small angles (unlike arccos((trace(Ra^T Rb) - 1) / 2), which loses half the digits).
    """
    s = np.linalg.norm(Ra - Rb) / (2.0 * np.sqrt(2.0))
    return float(2.0 * np.arcsin(min(s, 1.0)))


def pinocchio_errors(n: int = PIN_SAMPLES, seed: int = PIN_SEED, robot: RobotModel | None = None) -> dict[str, float]:
    """Largest differences between our forward kinematics and pinocchio's on the third-party URDF.

    Over ``n`` configurations drawn uniformly within the joint limits (seeded): ``link_position`` is the largest
    distance between a link origin (link_1..link_6) of ours and pinocchio's, m; ``link_rotation`` the largest angle
    between their link orientations, rad; ``tcp_position`` and ``tcp_rotation`` the same for the tool centre point
    (the efficiency controller's default tool point in the flange frame, added to pinocchio's model as a frame on
    ``flange``). ``robot`` defaults to :func:`lr_mate_200id7l`. Needs pinocchio and the URDF. Reproduce with
    ``.venv/bin/python -c "import sys; sys.path[:0] = ['tests']; import test_robot as t; print(t.pinocchio_errors())"``
    """
    import pinocchio as pin  # optional dependency, imported only here

    assert URDF is not None, "URDF absent"
    robot = lr_mate_200id7l() if robot is None else robot
    model = pin.buildModelFromUrdf(str(URDF))
    assert [model.names[i] for i in range(1, model.njoints)] == [f"joint_{i}" for i in range(1, 7)]
    tool_point = np.asarray(EfficiencyConfig().tool_point, dtype=np.float64)
    flange = model.frames[model.getFrameId("flange")]
    tcp_placement = flange.placement * pin.SE3(np.eye(3), tool_point)
    tcp_id = model.addFrame(
        pin.Frame("tcp", flange.parentJoint, model.getFrameId("flange"), tcp_placement, pin.FrameType.OP_FRAME)
    )
    link_ids = [model.getFrameId(name) for name in LINKS]
    data = model.createData()
    rng = np.random.default_rng(seed)
    err = dict.fromkeys(("link_position", "link_rotation", "tcp_position", "tcp_rotation"), 0.0)
    for q in _random_q(rng, robot, n):
        pin.forwardKinematics(model, data, q)
        pin.updateFramePlacements(model, data)
        ours = robot.fk(q)
        for i, fid in enumerate(link_ids, start=1):
            M = data.oMf[fid]
            err["link_position"] = max(err["link_position"], float(np.linalg.norm(ours[i, :3, 3] - M.translation)))
            err["link_rotation"] = max(err["link_rotation"], _rotation_angle(ours[i, :3, :3], M.rotation))
        M = data.oMf[tcp_id]
        tcp = robot.points(q, "link_6", tool_point)
        err["tcp_position"] = max(err["tcp_position"], float(np.linalg.norm(tcp - M.translation)))
        err["tcp_rotation"] = max(err["tcp_rotation"], _rotation_angle(robot.flange(q)[:3, :3], M.rotation))
    return err


@needs_urdf
def test_every_link_pose_matches_pinocchio() -> None:
    pytest.importorskip("pinocchio", reason=PIN_SKIP_REASON)
    err = pinocchio_errors()
    figures = ", ".join(f"{k} {v:.3g}" for k, v in err.items())
    msg = f"max over {PIN_SAMPLES} configurations within the limits (m, rad): {figures}"
    assert err["link_position"] < 1e-12 and err["tcp_position"] < 1e-12, msg
    assert err["link_rotation"] < 1e-12 and err["tcp_rotation"] < 1e-12, msg


@needs_urdf
def test_pinocchio_errors_see_a_displaced_robot() -> None:
    """The measure is not blind: a base moved 1 mm, or turned 1 mrad about z, shows up as exactly that."""
    pytest.importorskip("pinocchio", reason=PIN_SKIP_REASON)
    shifted = np.eye(4)
    shifted[:3, 3] = [0.0, 1e-3, 0.0]
    err = pinocchio_errors(n=20, robot=lr_mate_200id7l(base=shifted))
    np.testing.assert_allclose([err["link_position"], err["tcp_position"]], 1e-3, rtol=1e-9)
    assert err["link_rotation"] < 1e-12 and err["tcp_rotation"] < 1e-12
    c, s = np.cos(1e-3), np.sin(1e-3)
    turned = np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])
    err = pinocchio_errors(n=20, robot=lr_mate_200id7l(base=turned))
    np.testing.assert_allclose([err["link_rotation"], err["tcp_rotation"]], 1e-3, rtol=1e-9)
    assert 0.0 < err["link_position"] < 2e-3 and 0.0 < err["tcp_position"] < 2e-3  # reach < 2 m


# -- limits and the collaborative cap --------------------------------------------------------------------------


def test_limits_sane(robot: RobotModel) -> None:
    lim = robot.limits
    assert np.all(lim.q_min < lim.q_max)
    assert np.all(lim.qd_max > 0) and np.all(lim.qdd_max > 0)
    assert lim.within(np.zeros(6)) and not lim.within(lim.q_max + 0.01)
    np.testing.assert_allclose(np.rad2deg(robot.qd_collab), [35, 35, 50, 50, 50, 50])
    assert np.all(robot.qd_cap <= lim.qd_max)


def test_clip_velocity_applies_collaborative_cap(robot: RobotModel) -> None:
    cap = np.deg2rad([35, 35, 50, 50, 50, 50])
    qd = np.array([2.0, -2.0, 0.1, -0.1, 5.0, -5.0])
    out = robot.clip_velocity(qd)
    np.testing.assert_allclose(out, [cap[0], -cap[1], 0.1, -0.1, cap[4], -cap[5]])
    scaled = robot.clip_velocity(qd, preserve_direction=True)
    assert np.all(np.abs(scaled) <= cap + 1e-15)
    np.testing.assert_allclose(scaled / qd, scaled[0] / qd[0])  # one factor for all joints
    small = np.full(6, 0.1)
    np.testing.assert_array_equal(robot.clip_velocity(small, preserve_direction=True), small)
    # configurable cap, never above the robot's own speed limits
    fast = lr_mate_200id7l(qd_collab=np.full(6, 100.0))
    np.testing.assert_array_equal(fast.clip_velocity(np.full(6, 1e3)), fast.limits.qd_max)


def test_validation() -> None:
    with pytest.raises(ConfigError, match="q_min must be < q_max"):
        JointLimits(q_min=np.ones(6), q_max=np.zeros(6), qd_max=np.ones(6), qdd_max=np.ones(6))
    with pytest.raises(ConfigError, match="qd_max must be > 0"):
        lr_mate_200id7l(qd_max=np.zeros(6))
    with pytest.raises(ConfigError, match="shape"):
        lr_mate_200id7l(qd_collab=np.ones(5))
    with pytest.raises(ConfigError, match="qd_collab must be > 0"):
        lr_mate_200id7l(qd_collab=-np.ones(6))
    with pytest.raises(ConfigError, match="not a rotation"):
        lr_mate_200id7l(base=np.diag([2.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ConfigError, match="unknown limit overrides"):
        lr_mate_200id7l(q_mn=np.zeros(6))
    robot = lr_mate_200id7l()
    with pytest.raises(ValueError, match="read-only"):
        robot.d[0] = 1.0


def test_point_jacobians_match_jacobian_per_link() -> None:
    model = lr_mate_200id7l()
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.uniform(model.limits.q_min, model.limits.q_max)
        links = rng.integers(0, 7, size=8)
        local = rng.normal(scale=0.2, size=(8, 3))
        world = np.array([model.points(q, int(k), p) for k, p in zip(links, local, strict=True)])
        got = model.point_jacobians(q, links, world)
        want = np.array([model.jacobian(q, int(k), p) for k, p in zip(links, local, strict=True)])
        np.testing.assert_allclose(got, want, atol=1e-12)
    with pytest.raises(ValueError, match="links"):
        model.point_jacobians(np.zeros(6), [7], np.zeros((1, 3)))

"""The generated URDF (workmate.control.urdf), read back with an independent reader and with pinocchio."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np
import pytest

from workmate.control import RobotModel, ToolCapsule, lr_mate_200id7l, robot_capsules
from workmate.control.robot import LR_MATE_CAPSULES
from workmate.control.urdf import robot_urdf, rpy_from_rotation, urdf_transforms
from workmate.errors import ConfigError

# The names the episode log's /tf and joint states use (src/workmate/episode.py, _write_mcap), spelled out here
# rather than taken from the module under test.
TF_LINKS = [f"link_{i}" for i in range(7)]
TF_JOINTS = [f"joint_{i}" for i in range(1, 7)]
N_SAMPLES = 200


# -- an independent URDF reader (xml.etree: origin xyz/rpy, then rotation about <axis>) --------------------------


def _rot_axis(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rodrigues: rotation by ``angle`` about ``axis``."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * K @ K


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(y) Ry(p) Rx(r)."""
    ex, ey, ez = np.eye(3)
    return _rot_axis(ez, y) @ _rot_axis(ey, p) @ _rot_axis(ex, r)


def _floats(text: str | None, default: str = "0 0 0") -> list[float]:
    return [float(x) for x in (text if text is not None else default).split()]


def _pose(el: ET.Element | None) -> np.ndarray:
    T = np.eye(4)
    if el is not None:
        T[:3, :3] = _rpy(*_floats(el.get("rpy")))
        T[:3, 3] = _floats(el.get("xyz"))
    return T


@dataclass
class Joint:
    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    limit: dict[str, float] = field(default_factory=dict)


@dataclass
class Shape:
    """One <visual> or <collision>: its name, pose in the link frame, geometry tag and attributes."""

    name: str
    pose: np.ndarray
    kind: str
    attrs: dict[str, float]


class Urdf:
    """Every link and joint of a URDF text, and forward kinematics over its tree."""

    def __init__(self, text: str) -> None:
        root = ET.fromstring(text)
        assert root.tag == "robot"
        self.links = [link.get("name") for link in root.findall("link")]
        self.joints: list[Joint] = []
        for j in root.findall("joint"):
            lim = j.find("limit")
            self.joints.append(
                Joint(
                    name=str(j.get("name")),
                    type=str(j.get("type")),
                    parent=str(j.find("parent").get("link")),  # type: ignore[union-attr]
                    child=str(j.find("child").get("link")),  # type: ignore[union-attr]
                    origin=_pose(j.find("origin")),
                    axis=np.array(_floats(j.find("axis").get("xyz") if j.find("axis") is not None else None, "1 0 0")),  # type: ignore[union-attr]
                    limit={k: float(v) for k, v in lim.attrib.items()} if lim is not None else {},
                )
            )
        self.shapes: dict[str, dict[str, list[Shape]]] = {}
        for link in root.findall("link"):
            per = self.shapes.setdefault(str(link.get("name")), {"visual": [], "collision": []})
            for tag in ("visual", "collision"):
                for el in link.findall(tag):
                    geom = list(el.find("geometry"))  # type: ignore[arg-type]
                    assert len(geom) == 1
                    g = geom[0]
                    attrs = {k: float(v) for k, v in g.attrib.items()}
                    per[tag].append(Shape(str(el.get("name")), _pose(el.find("origin")), g.tag, attrs))
        children = {j.child for j in self.joints}
        roots = [name for name in self.links if name not in children]
        assert len(roots) == 1, roots
        self.root = roots[0]

    def revolute(self) -> list[Joint]:
        return [j for j in self.joints if j.type == "revolute"]

    def fk(self, q: np.ndarray) -> dict[str, np.ndarray]:
        """Pose of every link in the root link's frame; revolute joints take ``q`` in file order."""
        angle = {j.name: float(qi) for j, qi in zip(self.revolute(), q, strict=True)}
        poses = {self.root: np.eye(4)}
        pending = list(self.joints)
        while pending:
            j = next(j for j in pending if j.parent in poses)
            pending.remove(j)
            M = np.eye(4)
            if j.type == "revolute":
                M[:3, :3] = _rot_axis(j.axis, angle[j.name])
            else:
                assert j.type == "fixed", j.type
            poses[j.child] = poses[j.parent] @ j.origin @ M
        return poses


def _random_q(rng: np.random.Generator, model: RobotModel, n: int) -> np.ndarray:
    return rng.uniform(model.limits.q_min, model.limits.q_max, size=(n, 6))


def _base() -> np.ndarray:
    """A base pose that is neither identity nor axis-aligned: turned about z and tilted, and moved."""
    T = np.eye(4)
    T[:3, :3] = _rot_axis(np.array([0.0, 0.0, 1.0]), 0.7) @ _rot_axis(np.array([1.0, 0.0, 0.0]), 0.2)
    T[:3, 3] = [1.0, -0.5, 0.8]
    return T


def _plain_dh(base: np.ndarray | None = None) -> RobotModel:
    """The LR Mate as a plain DH chain: link frames are the DH frames, off their joints' axes."""
    m = lr_mate_200id7l()
    return RobotModel(
        d=m.d,
        a=m.a,
        alpha=m.alpha,
        theta_offset=m.theta_offset,
        joint_sign=m.joint_sign,
        limits=m.limits,
        qd_collab=m.qd_collab,
        base=np.eye(4) if base is None else base,
    )


MODELS = {
    "lr_mate": lambda: lr_mate_200id7l(),
    "lr_mate_moved_base": lambda: lr_mate_200id7l(base=_base()),
    "plain_dh_moved_base": lambda: _plain_dh(_base()),
}


# -- names, tree, limits ---------------------------------------------------------------------------------------


def test_names_and_tree_are_the_logs() -> None:
    u = Urdf(robot_urdf(lr_mate_200id7l(), ToolCapsule()))
    assert u.root == "world"
    assert sorted(u.links) == sorted(["world", *TF_LINKS])
    assert [j.name for j in u.revolute()] == TF_JOINTS
    # a serial chain world -> link_0 -> ... -> link_6
    assert [(j.parent, j.child) for j in u.joints] == list(zip(["world", *TF_LINKS[:-1]], TF_LINKS, strict=True))
    assert u.joints[0].type == "fixed"
    # the vendor URDF's axes (shared/robots/fanuc_lrmate200id7l): z, y, -y, -x, -y, -x
    axes = [[0, 0, 1], [0, 1, 0], [0, -1, 0], [-1, 0, 0], [0, -1, 0], [-1, 0, 0]]
    np.testing.assert_array_equal([j.axis for j in u.revolute()], axes)


def test_limits_are_the_models() -> None:
    model = lr_mate_200id7l(q_max=np.array(lr_mate_200id7l().limits.q_max) - 0.1, qd_max=np.full(6, 2.5))
    u = Urdf(robot_urdf(model))
    assert [j.limit["lower"] for j in u.revolute()] == model.limits.q_min.tolist()
    assert [j.limit["upper"] for j in u.revolute()] == model.limits.q_max.tolist()
    assert [j.limit["velocity"] for j in u.revolute()] == [2.5] * 6
    assert all("effort" in j.limit for j in u.revolute())  # required by the URDF format


# -- forward kinematics --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", sorted(MODELS))
def test_forward_kinematics_is_the_models(which: str) -> None:
    model = MODELS[which]()
    u = Urdf(robot_urdf(model))
    if which.startswith("plain_dh"):  # links off their joint axes get an axis link each
        assert any(name.endswith("_axis") for name in u.links)
    rng = np.random.default_rng(11)
    err = 0.0
    for q in _random_q(rng, model, N_SAMPLES):
        ours, theirs = model.fk(q), u.fk(q)
        for i, name in enumerate(TF_LINKS):
            err = max(err, float(np.max(np.abs(ours[i] - theirs[name]))))
    assert err < 1e-9, f"{which}: max |T_urdf - T_model| = {err:.3g}"


@pytest.mark.parametrize("which", sorted(MODELS))
def test_tf_along_the_tree_chains_to_fk(which: str) -> None:
    model = MODELS[which]()
    u = Urdf(robot_urdf(model))
    edges = {(j.parent, j.child) for j in u.joints}
    rng = np.random.default_rng(12)
    for q in _random_q(rng, model, 20):
        tf = urdf_transforms(model, q)
        assert {(p, c) for p, c, _ in tf} == edges
        pose = {"world": np.eye(4)}
        for parent, child, T in tf:  # listed parents first
            pose[child] = pose[parent] @ T
        theirs = u.fk(q)
        for i, name in enumerate(TF_LINKS):
            np.testing.assert_allclose(pose[name], model.fk(q)[i], atol=1e-12)
            np.testing.assert_allclose(pose[name], theirs[name], atol=1e-9)
    with pytest.raises(ValueError, match="shape"):
        urdf_transforms(model, np.zeros(5))


# -- shapes ----------------------------------------------------------------------------------------------------


def _capsules_from_urdf(u: Urdf, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray, float]]:
    """World capsules (p, q, r) rebuilt from each link's cylinder, checked against its two spheres."""
    poses = u.fk(q)
    out = {}
    for link, per in u.shapes.items():
        assert [(s.name, s.kind, s.attrs) for s in per["visual"]] == [
            (s.name, s.kind, s.attrs) for s in per["collision"]
        ]
        for v, c in zip(per["visual"], per["collision"], strict=True):
            np.testing.assert_array_equal(v.pose, c.pose)
        by_name = {s.name: s for s in per["visual"]}
        for cyl in (s for s in per["visual"] if s.kind == "cylinder"):
            name = cyl.name.removesuffix("_cylinder")
            axis = cyl.pose[:3, 2]
            half = cyl.attrs["length"] / 2.0
            p_link, q_link = cyl.pose[:3, 3] - half * axis, cyl.pose[:3, 3] + half * axis
            r = cyl.attrs["radius"]
            for end, point in (("p", p_link), ("q", q_link)):
                sphere = by_name[f"{name}_sphere_{end}"]
                assert sphere.kind == "sphere" and sphere.attrs["radius"] == r
                np.testing.assert_allclose(sphere.pose[:3, 3], point, atol=1e-12)
            T = poses[link]
            out[name] = (T[:3, :3] @ p_link + T[:3, 3], T[:3, :3] @ q_link + T[:3, 3], r)
    return out


@pytest.mark.parametrize("tool", [None, ToolCapsule()])
def test_shapes_are_the_capsules(tool: ToolCapsule | None) -> None:
    model = lr_mate_200id7l(base=_base())
    u = Urdf(robot_urdf(model, tool))
    n_caps = len(LR_MATE_CAPSULES) + (tool is not None)
    assert sum(len(per["visual"]) for per in u.shapes.values()) == 3 * n_caps  # a cylinder and two spheres each
    rng = np.random.default_rng(13)
    for q in _random_q(rng, model, 50):
        caps, _ = robot_capsules(model, q, tool)
        rebuilt = _capsules_from_urdf(u, q)
        assert sorted(rebuilt) == sorted(caps.names)
        for k, name in enumerate(caps.names):
            p, qq, r = rebuilt[name]
            # either orientation of the axis describes the same capsule; ours keeps p -> q
            np.testing.assert_allclose(p, caps.p[k], atol=1e-9)
            np.testing.assert_allclose(qq, caps.q[k], atol=1e-9)
            assert r == caps.radius[k]


def test_zero_length_capsule_is_one_sphere_and_bad_rows_are_refused() -> None:
    rows = (("ball", 6, (0.1, 0.0, 0.0), (0.1, 0.0, 0.0), 0.04),)
    u = Urdf(robot_urdf(lr_mate_200id7l(), capsules=rows))
    (ball,) = u.shapes["link_6"]["visual"]
    assert (ball.name, ball.kind, ball.attrs) == ("ball_sphere", "sphere", {"radius": 0.04})
    np.testing.assert_array_equal(ball.pose[:3, 3], [0.1, 0.0, 0.0])
    model = lr_mate_200id7l()
    with pytest.raises(ConfigError, match="outside 0..6"):
        robot_urdf(model, capsules=(("x", 7, (0, 0, 0), (1, 0, 0), 0.1),))
    with pytest.raises(ConfigError, match="radius"):
        robot_urdf(model, capsules=(("x", 1, (0, 0, 0), (1, 0, 0), -0.1),))
    with pytest.raises(ConfigError, match="finite"):
        robot_urdf(model, capsules=(("x", 1, (0, 0, math.nan), (1, 0, 0), 0.1),))
    with pytest.raises(ConfigError, match="distinct"):
        robot_urdf(model, ToolCapsule(), capsules=(("tool", 1, (0, 0, 0), (1, 0, 0), 0.1),))


# -- roll, pitch, yaw ------------------------------------------------------------------------------------------


def test_rpy_round_trip_including_gimbal_lock() -> None:
    rng = np.random.default_rng(14)
    angles = [tuple(rng.uniform(-np.pi, np.pi, 3) * [1, 0.5, 1]) for _ in range(500)]
    # at and next to pitch = +-pi/2, where roll and yaw are not separable
    angles += [(0.3, s * (np.pi / 2 - e), -1.1) for s in (1, -1) for e in (0.0, 1e-13, 1e-9, 1e-6)]
    worst = 0.0
    for r, p, y in angles:
        R = _rpy(r, p, y)
        worst = max(worst, float(np.max(np.abs(_rpy(*rpy_from_rotation(R)) - R))))
    assert worst < 1e-12, worst
    roll, pitch, yaw = rpy_from_rotation(_rpy(0.3, 0.2, -1.1))
    assert (roll, pitch, yaw) == pytest.approx((0.3, 0.2, -1.1), abs=1e-14)


def test_text_is_deterministic_xml() -> None:
    a = robot_urdf(lr_mate_200id7l(), ToolCapsule())
    assert a == robot_urdf(lr_mate_200id7l(), ToolCapsule())
    assert a.startswith('<?xml version="1.0"?>\n<robot name="lr_mate_200id7l">')


# -- pinocchio (in the 'dev' and 'kin' extras) -------------------------------------------------------------------


def test_pinocchio_builds_it_with_our_kinematics_and_shapes() -> None:
    pin = pytest.importorskip(
        "pinocchio", reason="pinocchio not installed (in the 'dev' and 'kin' extras: pip install pin)"
    )
    model = lr_mate_200id7l(base=_base())
    tool = ToolCapsule()
    text = robot_urdf(model, tool)
    pm = pin.buildModelFromXML(text)
    assert [pm.names[i] for i in range(1, pm.njoints)] == TF_JOINTS
    np.testing.assert_array_equal(pm.lowerPositionLimit, model.limits.q_min)
    np.testing.assert_array_equal(pm.upperPositionLimit, model.limits.q_max)
    np.testing.assert_array_equal(pm.velocityLimit, model.limits.qd_max)
    data = pm.createData()
    frames = [pm.getFrameId(name) for name in TF_LINKS]
    try:
        geom = pin.buildGeomFromUrdfString(pm, text, pin.GeometryType.COLLISION)
    except Exception:  # noqa: BLE001 - a pinocchio built without its collision library: kinematics only
        geom = None
    if geom is not None:
        assert geom.ngeoms == 3 * (len(LR_MATE_CAPSULES) + 1)
        gdata = pin.GeometryData(geom)
    rng = np.random.default_rng(15)
    err = 0.0
    for q in _random_q(rng, model, N_SAMPLES):
        pin.forwardKinematics(pm, data, q)
        pin.updateFramePlacements(pm, data)
        ours = model.fk(q)
        for i, fid in enumerate(frames):
            M = data.oMf[fid]
            err = max(err, float(np.max(np.abs(ours[i, :3, 3] - M.translation))))
            err = max(err, float(np.max(np.abs(ours[i, :3, :3] - M.rotation))))
        if geom is not None:
            pin.updateGeometryPlacements(pm, data, geom, gdata)
            caps, _ = robot_capsules(model, q, tool)
            centres = np.array([gdata.oMg[k].translation for k in range(geom.ngeoms)])
            # every capsule end and mid-point is among pinocchio's shape centres
            for points in (caps.p, caps.q, (caps.p + caps.q) / 2.0):
                d = np.linalg.norm(points[:, None, :] - centres[None, :, :], axis=2).min(axis=1)
                err = max(err, float(d.max()))
    assert err < 1e-9, f"max difference to pinocchio {err:.3g}"

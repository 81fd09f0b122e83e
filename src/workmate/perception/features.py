"""Motion-classification features x_k = {w_k, h_k} (paper Section III.A).

``w_k`` is the wrist position in the world frame (m), ``h_k`` the velocities of selected finger keypoints (m/s),
here by finite difference over the frames' own timestamps. A :class:`FeatureSpec` names the joints of each part;
:data:`FULL_FEATURES` is the paper's, :data:`WRIST_FEATURES` serves sources that carry the wrist only (the
card-task recordings). The layout of x_k is all positions (x, y, z per joint, in spec order), then all
velocities (vx, vy, vz per joint); :attr:`FeatureSpec.names` spells it out.

Frames (:attr:`FeatureSpec.frame`), so that features need not depend on where a person stands or how tall they are:

* ``world`` (the paper's): positions and velocities in the world frame; names ``wrist_right.x``, ``wrist_right.vx``.
* ``body``: positions relative to the torso (``spine_shoulder``), turned about the vertical with the shoulders
  (x along the horizontal shoulder line, to the person's right; y forward; z up) and divided by the shoulder width
  (the running mean of the widths seen so far in the stream, so a person's size and not one frame's noise sets
  it); velocities are the world velocities turned and scaled the same way (shoulder widths per second). Names
  ``body:wrist_right.x``, ``body:wrist_right.vx``. Until the shoulders and ``spine_shoulder`` have been seen the
  frame is unknown: features are 0 and :attr:`FeatureExtractor.ready` is False; a frame without them keeps the
  last known body frame.
* ``start``: for recordings with the wrist only (the card task): positions are displacements from the joint's
  first position in the stream (a clip, or a recording since the last reset), velocities the world velocities.
  Names ``start:wrist_right.x``, ``start:wrist_right.vx``; plus optional speeds ``start:wrist_right.speed`` (m/s)
  and accelerations ``start:wrist_right.accel`` (the change of speed per second), after the velocities.

:func:`spec_from_names` rebuilds a spec from the names a model file records (old files name world features).

Missing data (the input should already be cleaned by :class:`~workmate.perception.stream.StreamCleaner`, but the
extractor does not rely on it): a joint that is absent or invalid in a frame holds its last known position, with
velocity 0 while held; when it comes back, its velocity is the displacement since its last known position over
the time since then. Before a joint has ever been seen it contributes zeros and :attr:`FeatureExtractor.ready`
is False. A frame that is not a :class:`PoseFrame`, or whose timestamp is not finite or not later than the
previous frame's, changes nothing: ``step`` returns the previous features again.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np

from workmate.errors import ConfigError
from workmate.perception.frame import FINGER_JOINTS, FloatArray, PoseFrame


@dataclass(frozen=True)
class FeatureSpec:
    """Which joints give positions (m) and which give velocities (m/s) in the feature vector."""

    position_joints: tuple[str, ...]
    velocity_joints: tuple[str, ...]
    frame: str = "world"
    speed_joints: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.frame not in FRAMES:
            raise ConfigError(f"FeatureSpec.frame: {self.frame!r} given; allowed: {', '.join(FRAMES)}")
        for fld in ("position_joints", "velocity_joints", "speed_joints"):
            names = getattr(self, fld)
            if isinstance(names, str) or not all(isinstance(n, str) and n for n in names):
                raise ConfigError(f"FeatureSpec.{fld} must be a tuple of non-empty joint names, got {names!r}")
            names = tuple(names)
            if len(set(names)) != len(names):
                raise ConfigError(f"FeatureSpec.{fld} has duplicate joints in {names}; name each joint once")
            object.__setattr__(self, fld, names)
        if not self.position_joints and not self.velocity_joints:
            raise ConfigError("FeatureSpec needs at least one position or velocity joint, got none")
        if self.speed_joints and self.frame != "start":
            raise ConfigError("FeatureSpec.speed_joints: speeds are a feature of the 'start' frame only")

    @property
    def dim(self) -> int:
        """Length of the feature vector: 3 per position joint, 3 per velocity joint, 2 per speed joint."""
        return 3 * (len(self.position_joints) + len(self.velocity_joints)) + 2 * len(self.speed_joints)

    @property
    def joints(self) -> tuple[str, ...]:
        """Every joint the features read (the body frame's reference joints not included)."""
        return tuple(dict.fromkeys(self.position_joints + self.velocity_joints + self.speed_joints))

    @property
    def required_joints(self) -> tuple[str, ...]:
        """Every joint a frame must carry for all features to be seen (for ``body``: with the reference joints)."""
        return tuple(dict.fromkeys(self.joints + (BODY_REFERENCE if self.frame == "body" else ())))

    @property
    def names(self) -> tuple[str, ...]:
        """One name per feature, e.g. ``wrist_right.x`` ... ``hand_tip_right.vx``, or ``body:wrist_right.x``."""
        pre = "" if self.frame == "world" else f"{self.frame}:"
        pos = [f"{pre}{j}.{a}" for j in self.position_joints for a in ("x", "y", "z")]
        vel = [f"{pre}{j}.{a}" for j in self.velocity_joints for a in ("vx", "vy", "vz")]
        spd = [f"{pre}{j}.{a}" for j in self.speed_joints for a in ("speed", "accel")]
        return (*pos, *vel, *spd)


#: The frames a feature set can be in (see the module's docstring).
FRAMES = ("world", "body", "start")
#: The joints that fix the body frame: its origin and the shoulders (heading and scale).
BODY_ORIGIN = "spine_shoulder"
BODY_REFERENCE = (BODY_ORIGIN, "shoulder_left", "shoulder_right")
#: A shoulder width (m) below this, or a shoulder line closer than this to the vertical, fixes no body frame.
MIN_SHOULDER_WIDTH = 0.05

#: The paper's features: right wrist position and the velocities of the finger keypoints.
FULL_FEATURES = FeatureSpec(("wrist_right",), FINGER_JOINTS)
#: For sources that carry the wrist only (the card-task recordings): wrist position and wrist velocity.
WRIST_FEATURES = FeatureSpec(("wrist_right",), ("wrist_right",))
#: Both arms in the body frame: elbows, wrists and hands; velocities of the wrists, hands and finger keypoints.
BODY_FEATURES = FeatureSpec(
    ("elbow_right", "wrist_right", "hand_right", "elbow_left", "wrist_left", "hand_left"),
    ("wrist_right", "hand_right", *FINGER_JOINTS, "wrist_left", "hand_left"),
    frame="body",
)
#: The right arm in the body frame: the paper's features with the wrist relative to the torso.
BODY_RIGHT_FEATURES = FeatureSpec(("elbow_right", "wrist_right", "hand_right"), ("wrist_right", *FINGER_JOINTS), "body")
#: A wrist only, where it stands not counted: displacement from the stream's start, velocity, speed, acceleration.
WRIST_START_FEATURES = FeatureSpec(("wrist_right",), ("wrist_right",), "start", ("wrist_right",))
FEATURE_SPECS: dict[str, FeatureSpec] = {
    "full": FULL_FEATURES,
    "wrist": WRIST_FEATURES,
    "body": BODY_FEATURES,
    "body_right": BODY_RIGHT_FEATURES,
    "wrist_start": WRIST_START_FEATURES,
}


def feature_spec(name: str) -> FeatureSpec:
    """A built-in feature set by name: ``full`` (the paper's), ``wrist``, ``body``, ``body_right``, ``wrist_start``."""
    try:
        return FEATURE_SPECS[name]
    except KeyError:
        raise ConfigError(f"unknown feature set {name!r}; allowed: {', '.join(FEATURE_SPECS)}") from None


#: The name that asks for :func:`auto_spec` (training from recordings): features from the joints they carry.
AUTO = "auto"
#: :func:`auto_spec` uses a joint valid in at least this share of the frames.
AUTO_MIN_VALID = 0.5


def auto_spec(joints: Sequence[str], valid_share: Sequence[float]) -> tuple[FeatureSpec, str]:
    """The feature set for recordings whose joints are ``joints``, each valid in ``valid_share`` of the frames.

    A joint valid in at least :data:`AUTO_MIN_VALID` of the frames is used; the others (a sensor's occluded legs,
    keypoints it rarely finds) are left out. With the body frame's reference joints (:data:`BODY_REFERENCE`):
    the whole posture in the ``body`` frame: the position of every used joint but the frame's origin, and the
    velocity of every used joint, in the order of :data:`~workmate.perception.frame.JOINTS` (then any other
    names, sorted), so that where a person stands, which way they face and how tall they are do not count.
    Without them: the ``start`` frame (displacements from the stream's start, velocities, and the speeds of the
    wrists). Returns the spec and a sentence saying what was chosen and why; :class:`ConfigError` when no joint
    is valid often enough.
    """
    from workmate.perception.frame import JOINTS

    if len(joints) != len(valid_share):
        raise ConfigError(f"auto features: {len(joints)} joints but {len(valid_share)} valid shares")
    share = dict(zip(joints, (float(v) for v in valid_share), strict=True))
    order = [j for j in JOINTS if j in share] + sorted(j for j in share if j not in JOINTS)
    used = [j for j in order if share[j] >= AUTO_MIN_VALID]
    left = [j for j in order if share[j] < AUTO_MIN_VALID]
    if not used:
        shares = ", ".join(f"{j} {100 * share[j]:.0f} %" for j in order)
        raise ConfigError(f"auto features: no joint is valid in {100 * AUTO_MIN_VALID:.0f} % of the frames "
                          f"({shares}); nothing to learn from")  # fmt: skip
    dropped = f"; left out (valid in under {100 * AUTO_MIN_VALID:.0f} % of frames): {', '.join(left)}" if left else ""
    if all(j in used for j in BODY_REFERENCE):
        spec = FeatureSpec(tuple(j for j in used if j != BODY_ORIGIN), tuple(used), "body")
        why = f"body frame (the recordings carry {', '.join(BODY_REFERENCE)}) over {len(used)} joints"
    else:
        wrists = tuple(j for j in ("wrist_right", "wrist_left") if j in used)
        spec = FeatureSpec(tuple(used), tuple(used), "start", wrists)
        lacking = ", ".join(j for j in BODY_REFERENCE if j not in used)
        why = f"start frame (no {lacking} for a body frame) over {len(used)} joints"
    return spec, why + dropped


_AXES = {"x": "p", "y": "p", "z": "p", "vx": "v", "vy": "v", "vz": "v", "speed": "s", "accel": "s"}


def spec_from_names(names: Sequence[str]) -> FeatureSpec:
    """The :class:`FeatureSpec` whose :attr:`~FeatureSpec.names` are ``names`` (as a motion model records them).

    ``wrist_right.x`` is a world-frame feature (the names of old model files), ``body:wrist_right.x`` one in the
    body frame, ``start:wrist_right.x`` a displacement from the stream's start. Raises :class:`ConfigError` for
    names that no spec makes (mixed frames, an unknown axis, an order other than the spec's).
    """
    names = tuple(names)
    frames: set[str] = set()
    parts: dict[str, list[str]] = {"p": [], "v": [], "s": []}
    for n in names:
        if not isinstance(n, str):
            raise ConfigError(f"feature name {n!r} is not a string")
        frame, _, rest = n.rpartition(":")
        joint, _, axis = rest.rpartition(".")
        if not joint or axis not in _AXES:
            raise ConfigError(f"feature name {n!r}: '[frame:]joint.axis' expected, axis one of {', '.join(_AXES)}")
        frames.add(frame or "world")
        parts[_AXES[axis]].append(joint)
    if len(frames) != 1:
        raise ConfigError(f"the features {names} mix frames {sorted(frames)}; one frame per feature set")
    try:
        spec = FeatureSpec(
            tuple(dict.fromkeys(parts["p"])),
            tuple(dict.fromkeys(parts["v"])),
            frames.pop(),
            tuple(dict.fromkeys(parts["s"])),
        )
    except ConfigError as exc:
        raise ConfigError(f"the features {names} are not a feature set this extractor makes: {exc}") from None
    if spec.names != names:
        raise ConfigError(f"the features {names} are not a feature set this extractor makes")
    return spec


class FeatureExtractor:
    """Streaming feature extraction: one :meth:`step` per frame, x_k of shape ``(spec.dim,)``."""

    def __init__(self, spec: FeatureSpec = FULL_FEATURES) -> None:
        self.spec = spec
        self._joints = spec.joints
        self._pos_idx = [self._joints.index(j) for j in spec.position_joints]
        self._vel_idx = [self._joints.index(j) for j in spec.velocity_joints]
        self._spd_idx = [self._joints.index(j) for j in spec.speed_joints]
        self.reset()

    def reset(self) -> None:
        """Forget everything seen so far (a new stream)."""
        n = len(self._joints)
        self._p = np.zeros((n, 3))  # last known position of each joint (m)
        self._t_seen = np.zeros(n)  # time of that position (s)
        self._known = np.zeros(n, dtype=bool)
        self._t_last: float | None = None
        self._x = np.zeros(self.spec.dim)
        self._p0 = np.zeros((n, 3))  # "start": the first position of each joint
        self._speed = np.zeros(n)  # "start": the last speed (m/s)
        # "body": rotation (rows: the body axes in world coordinates), origin, running mean of the shoulder width
        self._R = np.eye(3)
        self._origin = np.zeros(3)
        self._width_sum, self._width_n = 0.0, 0

    @property
    def ready(self) -> bool:
        """True once every joint of the spec (and, for ``body``, the body frame) has been seen at least once."""
        return bool(self._known.all()) and (self.spec.frame != "body" or self._width_n > 0)

    def _update_body(self, frame: PoseFrame) -> None:
        o, left, right = (frame.position(j) for j in BODY_REFERENCE)
        if o is None or left is None or right is None:
            return  # keep the last known body frame
        across = right - left
        flat = np.array([across[0], across[1], 0.0])
        norm = float(np.linalg.norm(flat))
        width = float(np.linalg.norm(across))
        if norm < MIN_SHOULDER_WIDTH or width < MIN_SHOULDER_WIDTH:
            return
        ex = flat / norm
        ez = np.array([0.0, 0.0, 1.0])
        self._R = np.stack([ex, np.cross(ez, ex), ez])  # x right, y forward, z up
        self._origin = o
        self._width_sum += width
        self._width_n += 1

    def step(self, frame: PoseFrame) -> FloatArray:
        """Features of one frame (positions, then velocities, then speeds; see the module). Never raises."""
        t = _time_of(frame)
        if t is None or (self._t_last is not None and t <= self._t_last):
            return self._x.copy()
        dt_frame = None if self._t_last is None else t - self._t_last
        self._t_last = t
        v = np.zeros((len(self._joints), 3))
        for i, name in enumerate(self._joints):
            p = frame.position(name)
            if p is None:
                continue  # held: last known position, velocity 0
            if self._known[i]:
                # h_k: backward difference since the joint's last known position
                v[i] = (p - self._p[i]) / (t - self._t_seen[i])
            else:
                self._p0[i] = p
            self._p[i], self._t_seen[i], self._known[i] = p, t, True
        frame_kind = self.spec.frame
        if frame_kind == "world":
            self._x = np.concatenate([self._p[self._pos_idx].ravel(), v[self._vel_idx].ravel()])
        elif frame_kind == "start":
            pos = np.where(self._known[:, None], self._p - self._p0, 0.0)
            speed = np.linalg.norm(v, axis=1)
            accel = (speed - self._speed) / dt_frame if dt_frame else np.zeros(len(speed))
            self._speed = speed
            sp = np.stack([speed, accel], axis=1)[self._spd_idx]
            self._x = np.concatenate([pos[self._pos_idx].ravel(), v[self._vel_idx].ravel(), sp.ravel()])
        else:
            self._update_body(frame)
            if self._width_n == 0:
                self._x = np.zeros(self.spec.dim)
            else:
                scale = self._width_sum / self._width_n
                pos = ((self._p - self._origin) @ self._R.T) / scale
                pos = np.where(self._known[:, None], pos, 0.0)
                vb = (v @ self._R.T) / scale
                self._x = np.concatenate([pos[self._pos_idx].ravel(), vb[self._vel_idx].ravel()])
        return self._x.copy()


def extract_features(frames: Iterable[PoseFrame], spec: FeatureSpec = FULL_FEATURES) -> FloatArray:
    """Features of a whole sequence, shape ``(T, spec.dim)``: the online :meth:`FeatureExtractor.step` in a loop."""
    extractor = FeatureExtractor(spec)
    rows = [extractor.step(f) for f in frames]
    return np.stack(rows) if rows else np.zeros((0, spec.dim))


def _time_of(frame: object) -> float | None:
    """The frame's timestamp (s) if it is a PoseFrame with a finite one, else None."""
    if not isinstance(frame, PoseFrame):
        return None
    try:
        t = float(frame.t)
    except (TypeError, ValueError):
        return None
    return t if math.isfinite(t) else None

"""Motion-classification features x_k = {w_k, h_k} (paper Section III.A).

``w_k`` is the wrist position in the world frame (m), ``h_k`` the velocities of selected finger keypoints (m/s),
here by finite difference over the frames' own timestamps. A :class:`FeatureSpec` names the joints of each part;
:data:`FULL_FEATURES` is the paper's, :data:`WRIST_FEATURES` serves sources that carry the wrist only (the
card-task recordings). The layout of x_k is all positions (x, y, z per joint, in spec order), then all
velocities (vx, vy, vz per joint); :attr:`FeatureSpec.names` spells it out.

Missing data (the input should already be cleaned by :class:`~workmate.perception.stream.StreamCleaner`, but the
extractor does not rely on it): a joint that is absent or invalid in a frame holds its last known position, with
velocity 0 while held; when it comes back, its velocity is the displacement since its last known position over
the time since then. Before a joint has ever been seen it contributes zeros and :attr:`FeatureExtractor.ready`
is False. A frame that is not a :class:`PoseFrame`, or whose timestamp is not finite or not later than the
previous frame's, changes nothing: ``step`` returns the previous features again.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from workmate.errors import ConfigError
from workmate.perception.frame import FINGER_JOINTS, FloatArray, PoseFrame


@dataclass(frozen=True)
class FeatureSpec:
    """Which joints give positions (m) and which give velocities (m/s) in the feature vector."""

    position_joints: tuple[str, ...]
    velocity_joints: tuple[str, ...]

    def __post_init__(self) -> None:
        for fld in ("position_joints", "velocity_joints"):
            names = getattr(self, fld)
            if isinstance(names, str) or not all(isinstance(n, str) and n for n in names):
                raise ConfigError(f"FeatureSpec.{fld} must be a tuple of non-empty joint names, got {names!r}")
            names = tuple(names)
            if len(set(names)) != len(names):
                raise ConfigError(f"FeatureSpec.{fld} has duplicate joints in {names}; name each joint once")
            object.__setattr__(self, fld, names)
        if not self.position_joints and not self.velocity_joints:
            raise ConfigError("FeatureSpec needs at least one position or velocity joint, got none")

    @property
    def dim(self) -> int:
        """Length of the feature vector: 3 per position joint plus 3 per velocity joint."""
        return 3 * (len(self.position_joints) + len(self.velocity_joints))

    @property
    def names(self) -> tuple[str, ...]:
        """One name per feature, e.g. ``wrist_right.x`` ... ``hand_tip_right.vx``."""
        pos = [f"{j}.{a}" for j in self.position_joints for a in ("x", "y", "z")]
        vel = [f"{j}.{a}" for j in self.velocity_joints for a in ("vx", "vy", "vz")]
        return (*pos, *vel)


#: The paper's features: right wrist position and the velocities of the finger keypoints.
FULL_FEATURES = FeatureSpec(("wrist_right",), FINGER_JOINTS)
#: For sources that carry the wrist only (the card-task recordings): wrist position and wrist velocity.
WRIST_FEATURES = FeatureSpec(("wrist_right",), ("wrist_right",))
FEATURE_SPECS: dict[str, FeatureSpec] = {"full": FULL_FEATURES, "wrist": WRIST_FEATURES}


def feature_spec(name: str) -> FeatureSpec:
    """A built-in feature set by name: ``full`` (the paper's) or ``wrist``."""
    try:
        return FEATURE_SPECS[name]
    except KeyError:
        raise ConfigError(f"unknown feature set {name!r}; allowed: {', '.join(FEATURE_SPECS)}") from None


class FeatureExtractor:
    """Streaming feature extraction: one :meth:`step` per frame, x_k of shape ``(spec.dim,)``."""

    def __init__(self, spec: FeatureSpec = FULL_FEATURES) -> None:
        self.spec = spec
        self._joints = tuple(dict.fromkeys(spec.position_joints + spec.velocity_joints))
        self._pos_idx = [self._joints.index(j) for j in spec.position_joints]
        self._vel_idx = [self._joints.index(j) for j in spec.velocity_joints]
        self.reset()

    def reset(self) -> None:
        """Forget everything seen so far (a new stream)."""
        n = len(self._joints)
        self._p = np.zeros((n, 3))  # last known position of each joint (m)
        self._t_seen = np.zeros(n)  # time of that position (s)
        self._known = np.zeros(n, dtype=bool)
        self._t_last: float | None = None
        self._x = np.zeros(self.spec.dim)

    @property
    def ready(self) -> bool:
        """True once every joint of the spec has been seen at least once."""
        return bool(self._known.all())

    def step(self, frame: PoseFrame) -> FloatArray:
        """Features of one frame: positions (m) then velocities (m/s). Never raises."""
        t = _time_of(frame)
        if t is None or (self._t_last is not None and t <= self._t_last):
            return self._x.copy()
        self._t_last = t
        v = np.zeros((len(self._joints), 3))
        for i, name in enumerate(self._joints):
            p = frame.position(name)
            if p is None:
                continue  # held: last known position, velocity 0
            if self._known[i]:
                # h_k: backward difference since the joint's last known position
                v[i] = (p - self._p[i]) / (t - self._t_seen[i])
            self._p[i], self._t_seen[i], self._known[i] = p, t, True
        self._x = np.concatenate([self._p[self._pos_idx].ravel(), v[self._vel_idx].ravel()])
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
